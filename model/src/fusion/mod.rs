//! RGB-depth fusion. AsymFormer (stages 2-4): LAFS selects features of the concatenated
//! modalities, CMA correlates them with cross-modal attention. CMX (every stage): FRM rectifies
//! each modality with the other's channel and spatial weights, FFM fuses them by cross
//! attention and a channel embedding.

pub mod cma;
pub mod ffm;
pub mod frm;
pub mod lafs;
