//! RGB-depth fusion of AsymFormer (stages 2-4): LAFS selects features of the concatenated
//! modalities, CMA correlates them with cross-modal attention.

pub mod cma;
pub mod lafs;
