//! Which burn backend runs the model. burn 0.22 models carry no backend type: the device
//! decides, so switching backend is choosing a device.
//!
//! The CPU backends are always there (flex) or one feature away (ndarray); the GPU backends
//! are cargo features of this crate, off by default so that the default build stays
//! CPU-only: `wgpu` (Vulkan, Metal, DX12, or a software Vulkan driver such as Mesa's
//! lavapipe) and `cuda` (NVIDIA). On a GPU backend the model runs burn's own kernels; this
//! crate's convolutions ([`crate::gemm_conv`]) are flex-only.

use burn::prelude::Device;
use serde::{Deserialize, Serialize};

/// Which backend runs the model (named `BackendKind` so that it does not shadow burn's
/// `Backend` trait).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// burn-flex, the pure-Rust CPU backend (default; about 20x faster than ndarray here).
    #[default]
    Flex,
    /// burn-ndarray (deprecated upstream), behind the `ndarray` cargo feature.
    Ndarray,
    /// burn's wgpu backend (cubecl kernels on Vulkan, Metal or DX12), behind the `wgpu`
    /// cargo feature.
    Wgpu,
    /// burn's CUDA backend (cubecl kernels on NVIDIA GPUs), behind the `cuda` cargo feature.
    Cuda,
}

/// Every backend, in the order `--help` lists them.
pub const BACKENDS: [BackendKind; 4] = [
    BackendKind::Flex,
    BackendKind::Ndarray,
    BackendKind::Wgpu,
    BackendKind::Cuda,
];

impl BackendKind {
    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Flex => "flex",
            BackendKind::Ndarray => "ndarray",
            BackendKind::Wgpu => "wgpu",
            BackendKind::Cuda => "cuda",
        }
    }

    /// Parses a command-line name.
    pub fn parse(name: &str) -> Result<Self, String> {
        BACKENDS
            .into_iter()
            .find(|b| b.name() == name)
            .ok_or_else(|| format!("unknown backend `{name}`: expected flex, ndarray, wgpu or cuda"))
    }

    /// Whether the backend computes on the CPU (one device: every core of the machine).
    pub fn is_cpu(self) -> bool {
        matches!(self, BackendKind::Flex | BackendKind::Ndarray)
    }

    /// Whether this build has the backend (its cargo feature was on).
    pub fn compiled_in(self) -> bool {
        match self {
            BackendKind::Flex => true,
            BackendKind::Ndarray => cfg!(feature = "ndarray"),
            BackendKind::Wgpu => cfg!(feature = "wgpu"),
            BackendKind::Cuda => cfg!(feature = "cuda"),
        }
    }

    /// The cargo feature that compiles the backend in (none for flex).
    fn feature(self) -> &'static str {
        match self {
            BackendKind::Flex => "",
            BackendKind::Ndarray => "ndarray",
            BackendKind::Wgpu => "wgpu",
            BackendKind::Cuda => "cuda",
        }
    }

    /// The backend's default device (for a GPU backend: the first GPU, or for wgpu the
    /// adapter wgpu prefers, which `CUBECL_WGPU_DEFAULT_DEVICE` overrides); an error if the
    /// backend was not compiled in.
    pub fn device(self) -> Result<Device, String> {
        self.devices(None).map(|mut d| d.swap_remove(0))
    }

    /// The devices a run uses: `None` for the backend's default device, or the GPU indices
    /// of `--devices` (CUDA's device numbers; for wgpu the discrete GPUs in the order wgpu
    /// lists them). A CPU backend has one device: asking it for several is an error, since
    /// it already runs on every core.
    #[cfg_attr(feature = "ndarray", allow(deprecated))]
    pub fn devices(self, indices: Option<&[usize]>) -> Result<Vec<Device>, String> {
        if !self.compiled_in() {
            return Err(format!(
                "the {} backend is not compiled in: rebuild with `--features {}` \
                 (for example `cargo xtask --features {} ...`, see docs/gpu.md)",
                self.name(),
                self.feature(),
                self.feature(),
            ));
        }
        if let Some(indices) = indices {
            if indices.is_empty() {
                return Err("`--devices` lists no device".into());
            }
            let mut sorted = indices.to_vec();
            sorted.sort_unstable();
            if sorted.windows(2).any(|w| w[0] == w[1]) {
                return Err(format!("`--devices` names a device twice: {indices:?}"));
            }
            if self.is_cpu() && indices != [0] {
                return Err(format!(
                    "the {} backend has one device (the CPU, all its cores): `--devices` is for GPU backends",
                    self.name()
                ));
            }
        }
        let one = |index: Option<usize>| -> Device {
            match self {
                BackendKind::Flex => Device::flex(),
                #[cfg(feature = "ndarray")]
                BackendKind::Ndarray => Device::ndarray(),
                #[cfg(feature = "wgpu")]
                BackendKind::Wgpu => Device::wgpu(match index {
                    None => burn::prelude::DeviceKind::DefaultDevice,
                    Some(i) => burn::prelude::DeviceKind::DiscreteGpu(i),
                }),
                #[cfg(feature = "cuda")]
                BackendKind::Cuda => Device::cuda(index.unwrap_or(0)),
                #[allow(unreachable_patterns)]
                _ => unreachable!("checked by `compiled_in` above: {index:?}"),
            }
        };
        Ok(match indices {
            None => vec![one(None)],
            Some(indices) => indices.iter().map(|&i| one(Some(i))).collect(),
        })
    }
}

/// Whether `device` (plain or autodiff) is burn-flex's: where this crate's own CPU kernels
/// (`gemm_conv`, `fused_norm`) run.
pub fn is_flex_device(device: &Device) -> bool {
    matches!(
        device.clone().without_autodiff().as_dispatch(),
        burn::backend::DispatchDevice::Flex(_)
    )
}

/// Whether `device` (plain or autodiff) computes on the CPU: flex or ndarray.
pub fn is_cpu_device(device: &Device) -> bool {
    #[cfg(feature = "ndarray")]
    if matches!(
        device.clone().without_autodiff().as_dispatch(),
        burn::backend::DispatchDevice::NdArray(_)
    ) {
        return true;
    }
    is_flex_device(device)
}

/// Parses `--devices`: comma-separated device indices (`0,1,2,3`), or a count (`4` is
/// `0,1,2,3`) when given as `N` with a leading `x` (`x4`).
pub fn parse_devices(text: &str) -> Result<Vec<usize>, String> {
    if let Some(count) = text.strip_prefix('x') {
        let n: usize = count
            .parse()
            .map_err(|_| format!("`--devices {text}`: expected xN with N a device count"))?;
        if n == 0 {
            return Err("`--devices x0` asks for no device".into());
        }
        return Ok((0..n).collect());
    }
    text.split(',')
        .map(|part| {
            part.trim()
                .parse::<usize>()
                .map_err(|_| format!("`--devices {text}`: `{part}` is not a device index"))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_backend_name_parses_back_and_unknown_names_are_refused() {
        for b in BACKENDS {
            assert_eq!(BackendKind::parse(b.name()), Ok(b));
        }
        let err = BackendKind::parse("metal").unwrap_err();
        assert!(err.contains("wgpu") && err.contains("cuda"), "{err}");
    }

    #[test]
    fn device_lists_parse_as_indices_or_counts() {
        assert_eq!(parse_devices("0,2"), Ok(vec![0, 2]));
        assert_eq!(parse_devices("x3"), Ok(vec![0, 1, 2]));
        assert!(parse_devices("x0").is_err());
        assert!(parse_devices("1,a").is_err());
    }

    #[test]
    fn a_backend_that_is_not_compiled_in_says_which_feature_to_turn_on() {
        for b in BACKENDS.into_iter().filter(|b| !b.compiled_in()) {
            let err = b.device().unwrap_err();
            assert!(err.contains(&format!("--features {}", b.feature())), "{err}");
        }
    }

    #[test]
    fn the_cpu_has_one_device_and_no_device_is_named_twice() {
        assert!(BackendKind::Flex.devices(Some(&[0])).is_ok());
        assert!(BackendKind::Flex.devices(Some(&[0, 1])).is_err());
        assert!(BackendKind::Flex.devices(Some(&[])).is_err());
        if BackendKind::Cuda.compiled_in() {
            assert!(BackendKind::Cuda.devices(Some(&[1, 1])).is_err());
        }
    }
}
