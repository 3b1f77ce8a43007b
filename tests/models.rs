//! End-to-end: `cotnav models`: every network with its parameter count.

use crate::common::*;

#[test]
fn models_lists_every_network_with_its_parameter_count() {
    let output = cotnav(&["models"]);
    assert!(output.status.success(), "{}", text(&output));
    let out = text(&output);
    // segmentation_models_pytorch's Unet(resnet50, in_channels=4, classes=1) has 32,524,241.
    says(&output, "| unet-resnet | paper (ResNet-50) | 32524241 |");
    // The official AsymFormer B0_T with one output class has 33,049,553.
    says(&output, "| asymformer | paper (B0_T) | 33049553 |");
    // The official DFormer-Large encoder-decoder with the Hamburger head and the official CMX
    // with MiT-B2, one output class each (scripts/reference/official_dformer_cmx.py).
    says(&output, "| dformer | paper (DFormer-Large) | 39010385 |");
    says(&output, "| cmx | paper (MiT-B2) | 66561417 |");
    assert_eq!(
        out.lines()
            .filter(|l| l.starts_with("| ") && !l.starts_with("| model"))
            .count(),
        12,
        "{out}"
    );
    // The small U-Net is the genuinely small CPU network: at most 2 M parameters.
    let small: usize = out
        .lines()
        .find(|l| l.starts_with("| unet-resnet | small"))
        .and_then(|l| l.trim_end_matches(" |").rsplit("| ").next())
        .and_then(|n| n.trim().parse().ok())
        .expect("a small U-Net row");
    assert!((500_000..=2_000_000).contains(&small), "{small}");
}
