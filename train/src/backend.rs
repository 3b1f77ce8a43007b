//! The execution backend of a run (docs/architecture.md §Training): `flex`, burn's pure-Rust CPU backend,
//! always; `tch`, LibTorch (PyTorch 2.9.0) on CPU or CUDA, when built with `--features tch`.
//! burn's CubeCL `cuda` backend is not offered: its build downloads an LLVM bundle
//! (tracel-llvm-bundler), which an offline build machine cannot.

use crate::error::{Result, TrainError};
use burn::tensor::Device;

/// The backends this build has, by config name.
pub fn built_in() -> Vec<&'static str> {
    let mut names = vec!["flex"];
    if cfg!(feature = "tch") {
        names.push("tch");
    }
    names
}

/// The device named by a config's `backend` and `device` (`cpu`, `cuda` or `cuda:N`).
pub fn device(backend: &str, device: &str) -> Result<Device> {
    let cuda: Option<usize> = match device {
        "cpu" => None,
        "cuda" => Some(0),
        other => match other.strip_prefix("cuda:").and_then(|i| i.parse().ok()) {
            Some(i) => Some(i),
            None => {
                return Err(TrainError::Config(format!(
                    "device: `{other}`; expected cpu, cuda or cuda:N"
                )))
            }
        },
    };
    match backend {
        "flex" if cuda.is_none() => Ok(Device::flex()),
        "flex" => Err(TrainError::Config(
            "device: flex runs on the CPU only; use backend = \"tch\"".to_string(),
        )),
        #[cfg(feature = "tch")]
        // burn deprecates burn-tch in favour of CubeCL, but LibTorch is the fast CPU path.
        #[allow(deprecated)]
        "tch" => match cuda {
            None => Ok(Device::libtorch()),
            Some(i) if i < cotnav_kernels::libtorch::cuda_devices() => Ok(Device::libtorch_cuda(i)),
            Some(_) => Err(TrainError::Config(cuda_refusal(device))),
        },
        _ => Err(TrainError::Config(format!(
            "backend: `{backend}` is not built in (this build has {}); `tch` needs \
             scripts/setup-libtorch.sh and `--features tch`",
            built_in().join(", ")
        ))),
    }
}

/// Why LibTorch cannot run on the CUDA device `device`: a CPU build of LibTorch, no GPU found,
/// or an index past the GPUs it sees.
#[cfg(feature = "tch")]
fn cuda_refusal(device: &str) -> String {
    let seen = cotnav_kernels::libtorch::cuda_devices();
    if !cotnav_kernels::libtorch::links_cuda() {
        format!(
            "device: `{device}`: this build's LibTorch is a CPU build, which sees no CUDA device \
             (on a machine with an NVIDIA GPU: scripts/setup-libtorch.sh --cuda, then rebuild \
             with `--features tch`)"
        )
    } else if seen == 0 {
        format!(
            "device: `{device}`: LibTorch sees no CUDA device; this build has LibTorch's CUDA \
             kernels, so the GPU is missing or its driver is not loaded (nvidia-smi lists the \
             GPUs it finds)"
        )
    } else {
        format!(
            "device: `{device}`: LibTorch sees {seen} CUDA device(s), cuda:0 to cuda:{}",
            seen - 1
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flex_is_always_there_and_bad_names_are_refused() {
        assert!(built_in().contains(&"flex"));
        assert_eq!(device("flex", "cpu").unwrap(), Device::flex());
        let err = |b: &str, d: &str| device(b, d).unwrap_err().to_string();
        assert!(err("torch", "cpu").contains("backend: `torch` is not built in"));
        assert!(err("flex", "gpu").contains("device: `gpu`; expected cpu, cuda or cuda:N"));
        assert!(err("flex", "cuda:1").contains("flex runs on the CPU only"));
    }
}
