//! Which burn backend runs the model. burn 0.22 models carry no backend type: the device
//! decides, so switching backend is choosing a device.

use burn::prelude::Device;
use serde::{Deserialize, Serialize};

/// Which backend runs the model: a CPU backend (named `BackendKind` so that it does not
/// shadow burn's `Backend` trait).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// burn-flex, the pure-Rust CPU backend (default; about 20x faster than ndarray here).
    #[default]
    Flex,
    /// burn-ndarray (deprecated upstream), behind the `ndarray` cargo feature.
    Ndarray,
}

impl BackendKind {
    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Flex => "flex",
            BackendKind::Ndarray => "ndarray",
        }
    }

    /// Parses a command-line name.
    pub fn parse(name: &str) -> Result<Self, String> {
        match name {
            "flex" => Ok(BackendKind::Flex),
            "ndarray" => Ok(BackendKind::Ndarray),
            other => Err(format!("unknown backend `{other}`: expected flex or ndarray")),
        }
    }

    /// The inference device of this backend; an error if the backend was not compiled in.
    // `Device::ndarray` is deprecated upstream; the backend stays an opt-in second CPU backend.
    #[cfg_attr(feature = "ndarray", allow(deprecated))]
    pub fn device(self) -> Result<Device, String> {
        match self {
            BackendKind::Flex => Ok(Device::flex()),
            #[cfg(feature = "ndarray")]
            BackendKind::Ndarray => Ok(Device::ndarray()),
            #[cfg(not(feature = "ndarray"))]
            BackendKind::Ndarray => Err(
                "the ndarray backend is not compiled in: rebuild with `--features gridnav-unet/ndarray`"
                    .into(),
            ),
        }
    }
}
