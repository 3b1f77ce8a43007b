//! The confidence extension, C-SAM (paper §III-D): a nested autoencoder trained on the
//! traversable-labelled pixels of SL-SAM scores every segmentation mask by how far its two
//! latents disagree; unlabelled masks it cannot explain become non-traversable.

pub mod aux_loss;
pub mod config;
pub mod histogram;
pub mod mask_weights;
pub mod pipeline;
pub mod score;
