//! The execution backend of a run (docs/architecture.md §Training): `flex`, burn's pure-Rust CPU backend,
//! always; `tch`, LibTorch (PyTorch 2.9.0) on CPU or CUDA, when built with `--features tch`.
//! burn's CubeCL `cuda` backend is not offered: its build downloads an LLVM bundle
//! (tracel-llvm-bundler), which an offline build machine cannot.

use crate::error::{Result, TrainError};
use burn::tensor::Device;
use cotnav_data::names::UnknownName;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A backend a run can train and infer on, by its config name (`backend = "flex"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// burn's pure-Rust CPU backend with cotnav-kernels' GEMM convolution: always built in.
    #[default]
    Flex,
    /// LibTorch (burn-tch) with its native convolution and batch norm, on CPU or CUDA: built in
    /// with `--features tch`.
    Tch,
}

impl Backend {
    /// Every backend cotnav knows, built in or not.
    pub const ALL: [Backend; 2] = [Backend::Flex, Backend::Tch];

    /// The backend's config name.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Flex => "flex",
            Backend::Tch => "tch",
        }
    }

    /// Whether this build has the backend.
    pub fn is_built_in(self) -> bool {
        match self {
            Backend::Flex => true,
            Backend::Tch => cfg!(feature = "tch"),
        }
    }
}

impl fmt::Display for Backend {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Backend {
    type Err = UnknownName;

    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        Backend::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| UnknownName {
                what: "backend",
                given: s.into(),
                expected: "flex or tch",
            })
    }
}

/// The device a backend runs on, by its config name: `cpu`, `cuda` (the first GPU) or `cuda:N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum ComputeDevice {
    /// The CPU, every core rayon (flex) or LibTorch's intra-op pool is given.
    #[default]
    Cpu,
    /// The CUDA GPU of this index (LibTorch only).
    Cuda(usize),
}

impl fmt::Display for ComputeDevice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ComputeDevice::Cpu => f.write_str("cpu"),
            ComputeDevice::Cuda(i) => write!(f, "cuda:{i}"),
        }
    }
}

impl FromStr for ComputeDevice {
    type Err = UnknownName;

    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        match s {
            "cpu" => Ok(ComputeDevice::Cpu),
            "cuda" => Ok(ComputeDevice::Cuda(0)),
            other => other
                .strip_prefix("cuda:")
                .and_then(|i| i.parse().ok())
                .map(ComputeDevice::Cuda)
                .ok_or_else(|| UnknownName {
                    what: "device",
                    given: other.into(),
                    expected: "cpu, cuda or cuda:N",
                }),
        }
    }
}

impl TryFrom<String> for ComputeDevice {
    type Error = UnknownName;

    fn try_from(s: String) -> std::result::Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<ComputeDevice> for String {
    fn from(device: ComputeDevice) -> String {
        device.to_string()
    }
}

/// The backends this build has.
pub fn built_in() -> Vec<Backend> {
    Backend::ALL
        .into_iter()
        .filter(|b| b.is_built_in())
        .collect()
}

/// burn's device for `backend` on `device`, or why this build or machine cannot run it.
pub fn device(backend: Backend, device: ComputeDevice) -> Result<Device> {
    match (backend, device) {
        (Backend::Flex, ComputeDevice::Cpu) => Ok(Device::flex()),
        (Backend::Flex, ComputeDevice::Cuda(_)) => Err(TrainError::Config(
            "device: flex runs on the CPU only; use backend = \"tch\"".to_string(),
        )),
        #[cfg(feature = "tch")]
        // burn deprecates burn-tch in favour of CubeCL, but LibTorch is the fast CPU path.
        #[allow(deprecated)]
        (Backend::Tch, ComputeDevice::Cpu) => Ok(Device::libtorch()),
        #[cfg(feature = "tch")]
        #[allow(deprecated)]
        (Backend::Tch, ComputeDevice::Cuda(i)) => {
            if i < cotnav_kernels::libtorch::cuda_devices() {
                Ok(Device::libtorch_cuda(i))
            } else {
                Err(TrainError::Config(cuda_refusal(device)))
            }
        }
        #[cfg(not(feature = "tch"))]
        (Backend::Tch, _) => Err(TrainError::Config(format!(
            "backend: `tch` is not built in (this build has {}); `tch` needs \
             scripts/setup-libtorch.sh and `--features tch`",
            built_in()
                .iter()
                .map(|b| b.name())
                .collect::<Vec<_>>()
                .join(", ")
        ))),
    }
}

/// Why LibTorch cannot run on the CUDA device `device`: a CPU build of LibTorch, no GPU found,
/// or an index past the GPUs it sees.
#[cfg(feature = "tch")]
fn cuda_refusal(device: ComputeDevice) -> String {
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
    fn names_round_trip_and_bad_names_are_refused() {
        for backend in Backend::ALL {
            assert_eq!(backend.name().parse::<Backend>().unwrap(), backend);
        }
        for (name, parsed) in [
            ("cpu", ComputeDevice::Cpu),
            ("cuda", ComputeDevice::Cuda(0)),
            ("cuda:3", ComputeDevice::Cuda(3)),
        ] {
            assert_eq!(name.parse::<ComputeDevice>().unwrap(), parsed);
            assert_eq!(parsed.to_string().parse::<ComputeDevice>().unwrap(), parsed);
        }
        assert_eq!(ComputeDevice::Cuda(0).to_string(), "cuda:0");
        assert_eq!(
            "torch".parse::<Backend>().unwrap_err().to_string(),
            "unknown backend `torch`; expected flex or tch"
        );
        for bad in ["gpu", "cuda:", "cuda:x", "cuda:-1", "CPU"] {
            assert_eq!(
                bad.parse::<ComputeDevice>().unwrap_err().to_string(),
                format!("unknown device `{bad}`; expected cpu, cuda or cuda:N")
            );
        }
    }

    #[test]
    fn flex_is_always_there_and_runs_on_the_cpu_only() {
        assert!(built_in().contains(&Backend::Flex));
        assert_eq!(built_in().contains(&Backend::Tch), cfg!(feature = "tch"));
        assert_eq!(
            device(Backend::Flex, ComputeDevice::Cpu).unwrap(),
            Device::flex()
        );
        let err = |b, d| device(b, d).unwrap_err().to_string();
        assert!(err(Backend::Flex, ComputeDevice::Cuda(1)).contains("flex runs on the CPU only"));
        if !cfg!(feature = "tch") {
            assert!(err(Backend::Tch, ComputeDevice::Cpu)
                .contains("backend: `tch` is not built in (this build has flex)"));
        }
    }

    /// LibTorch runs on the CPU, and a GPU it does not see is refused saying why: CI's slim
    /// LibTorch is a CPU build; a CUDA build sees fewer than 100 GPUs.
    #[cfg(feature = "tch")]
    #[test]
    #[allow(deprecated)]
    fn tch_runs_on_the_cpu_and_names_why_it_cannot_run_on_a_gpu() {
        assert_eq!(
            device(Backend::Tch, ComputeDevice::Cpu).unwrap(),
            Device::libtorch()
        );
        let err = device(Backend::Tch, ComputeDevice::Cuda(99))
            .unwrap_err()
            .to_string();
        let why = if !cotnav_kernels::libtorch::links_cuda() {
            "this build's LibTorch is a CPU build"
        } else if cotnav_kernels::libtorch::cuda_devices() == 0 {
            "LibTorch sees no CUDA device"
        } else {
            "CUDA device(s), cuda:0 to cuda:"
        };
        assert!(
            err.starts_with("device: `cuda:99`: ") && err.contains(why),
            "{err}"
        );
    }
}
