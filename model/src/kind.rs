//! The networks cotnav builds and their sizes, by name: one spelling each in configs, the
//! command line, reports, ONNX metadata and file names.

use crate::ModelError;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A network of cotnav (paper §III-E/F).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum ModelKind {
    /// The U-Net with a ResNet encoder, the paper's baseline.
    #[serde(rename = "unet-resnet")]
    UNetResNet,
    /// The AsymFormer-like RGB-D network, the paper's best.
    #[serde(rename = "asymformer")]
    AsymFormer,
    /// DFormer, an RGB-D encoder with a Hamburger head (paper Table I).
    #[serde(rename = "dformer")]
    DFormer,
    /// CMX, two Mix-Transformer branches with cross-modal rectification and fusion (Table I).
    #[serde(rename = "cmx")]
    Cmx,
    /// C-SAM's nested autoencoder (paper §III-E); not a COT network. `autoencoder` was its name
    /// in `cotnav export` before 0.2 and is still read.
    #[serde(rename = "nested-autoencoder", alias = "autoencoder")]
    NestedAutoencoder,
}

/// A configuration of a network: `small` (U-Net-ResNet only: a quarter-width ResNet-18),
/// `tiny` (CPU tests and demos) or `paper` (the authors' configuration: ResNet-50 U-Net,
/// AsymFormer B0_T, DFormer-Large, CMX-B2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelSize {
    /// A quarter-width ResNet-18 U-Net, 0.9 M parameters.
    Small,
    /// The small configuration of each network.
    Tiny,
    /// The paper's configuration (ResNet-50 U-Net, AsymFormer B0_T, DFormer-Large, CMX-B2).
    Paper,
}

impl ModelKind {
    /// Every kind, the COT networks first.
    pub const ALL: [ModelKind; 5] = [
        ModelKind::UNetResNet,
        ModelKind::AsymFormer,
        ModelKind::DFormer,
        ModelKind::Cmx,
        ModelKind::NestedAutoencoder,
    ];

    /// The COT networks of the paper's Table I, in its order.
    pub const COT_NETWORKS: [ModelKind; 4] = [
        ModelKind::UNetResNet,
        ModelKind::DFormer,
        ModelKind::Cmx,
        ModelKind::AsymFormer,
    ];

    /// The kind's name.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::UNetResNet => "unet-resnet",
            ModelKind::AsymFormer => "asymformer",
            ModelKind::DFormer => "dformer",
            ModelKind::Cmx => "cmx",
            ModelKind::NestedAutoencoder => "nested-autoencoder",
        }
    }

    /// Whether the network predicts COT (the autoencoder reconstructs its input instead).
    pub fn predicts_cot(self) -> bool {
        self != ModelKind::NestedAutoencoder
    }

    /// The sizes cotnav builds of this kind.
    pub fn sizes(self) -> &'static [ModelSize] {
        match self {
            ModelKind::UNetResNet => &[ModelSize::Small, ModelSize::Tiny, ModelSize::Paper],
            ModelKind::AsymFormer
            | ModelKind::DFormer
            | ModelKind::Cmx
            | ModelKind::NestedAutoencoder => &[ModelSize::Tiny, ModelSize::Paper],
        }
    }

    /// What `size` of this kind builds, as `cotnav models` and `cotnav bench model` name it
    /// (the paper's names for the paper configurations).
    pub fn config_name(self, size: ModelSize) -> &'static str {
        match (self, size) {
            (ModelKind::UNetResNet, ModelSize::Small) => "small (ResNet-18, quarter width)",
            (ModelKind::UNetResNet, ModelSize::Tiny) => "tiny (ResNet-18)",
            (ModelKind::UNetResNet, ModelSize::Paper) => "paper (ResNet-50)",
            (ModelKind::AsymFormer, ModelSize::Paper) => "paper (B0_T)",
            (ModelKind::DFormer, ModelSize::Paper) => "paper (DFormer-Large)",
            (ModelKind::Cmx, ModelSize::Paper) => "paper (MiT-B2)",
            (_, size) => size.name(),
        }
    }

    /// `Err` naming the sizes of this kind when `size` is not one of them.
    pub fn check_size(self, size: ModelSize) -> Result<(), ModelError> {
        if self.sizes().contains(&size) {
            return Ok(());
        }
        Err(ModelError::Size { kind: self, size })
    }
}

impl ModelSize {
    /// The size's name.
    pub fn name(self) -> &'static str {
        match self {
            ModelSize::Small => "small",
            ModelSize::Tiny => "tiny",
            ModelSize::Paper => "paper",
        }
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Display for ModelSize {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ModelKind {
    type Err = ModelError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "autoencoder" {
            return Ok(ModelKind::NestedAutoencoder);
        }
        ModelKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| ModelError::UnknownName {
                what: "model",
                given: s.into(),
                expected: "unet-resnet, asymformer, dformer, cmx or nested-autoencoder",
            })
    }
}

impl FromStr for ModelSize {
    type Err = ModelError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [ModelSize::Small, ModelSize::Tiny, ModelSize::Paper]
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| ModelError::UnknownName {
                what: "size",
                given: s.into(),
                expected: "small, tiny or paper",
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_name_parses_back_and_serialises_the_same() {
        for kind in ModelKind::ALL {
            assert_eq!(kind.name().parse::<ModelKind>().unwrap(), kind);
            let json = serde_json::to_string(&kind).unwrap();
            assert_eq!(json, format!("\"{kind}\""));
            assert_eq!(serde_json::from_str::<ModelKind>(&json).unwrap(), kind);
        }
        for size in [ModelSize::Small, ModelSize::Tiny, ModelSize::Paper] {
            assert_eq!(size.name().parse::<ModelSize>().unwrap(), size);
            assert_eq!(serde_json::to_string(&size).unwrap(), format!("\"{size}\""));
        }
    }

    #[test]
    fn the_old_autoencoder_spelling_is_still_read() {
        assert_eq!(
            "autoencoder".parse::<ModelKind>().unwrap(),
            ModelKind::NestedAutoencoder
        );
        let old: ModelKind = serde_json::from_str("\"autoencoder\"").unwrap();
        assert_eq!(old, ModelKind::NestedAutoencoder);
        assert!("unet"
            .parse::<ModelKind>()
            .unwrap_err()
            .to_string()
            .contains("unet-resnet"));
    }

    #[test]
    fn sizes_are_checked_per_kind() {
        assert!(ModelKind::UNetResNet.check_size(ModelSize::Small).is_ok());
        assert_eq!(
            ModelKind::AsymFormer
                .check_size(ModelSize::Small)
                .unwrap_err()
                .to_string(),
            "`small`; expected tiny, paper for asymformer"
        );
    }
}
