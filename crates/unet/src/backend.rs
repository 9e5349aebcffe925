//! Which burn backend runs the model. burn 0.22 models carry no backend type: the device
//! decides, so switching backend is choosing a device.

use burn::prelude::Device;
use serde::{Deserialize, Serialize};

/// A CPU backend.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// burn-flex, the pure-Rust CPU backend (default; about 20x faster than ndarray here).
    #[default]
    Flex,
    /// burn-ndarray (deprecated upstream), behind the `ndarray` cargo feature.
    Ndarray,
}

impl Backend {
    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Flex => "flex",
            Backend::Ndarray => "ndarray",
        }
    }

    /// Parses a command-line name.
    pub fn parse(name: &str) -> Result<Self, String> {
        match name {
            "flex" => Ok(Backend::Flex),
            "ndarray" => Ok(Backend::Ndarray),
            other => Err(format!("unknown backend `{other}`: expected flex or ndarray")),
        }
    }

    /// The inference device of this backend; an error if the backend was not compiled in.
    // `Device::ndarray` is deprecated upstream; the backend stays an opt-in second CPU backend.
    #[cfg_attr(feature = "ndarray", allow(deprecated))]
    pub fn device(self) -> Result<Device, String> {
        match self {
            Backend::Flex => Ok(Device::flex()),
            #[cfg(feature = "ndarray")]
            Backend::Ndarray => Ok(Device::ndarray()),
            #[cfg(not(feature = "ndarray"))]
            Backend::Ndarray => Err(
                "the ndarray backend is not compiled in: rebuild with `--features gridnav-unet/ndarray`"
                    .into(),
            ),
        }
    }
}
