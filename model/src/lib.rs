//! Neural networks of cotnav (paper §III-E/F): U-Net-ResNet, AsymFormer-like and the nested autoencoder.
