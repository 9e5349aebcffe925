//! `--backend` and `--devices`, shared by `train`, `eval`, `infer` and `bench unet`.

use anyhow::{Result, bail};
use gridnav_unet::BackendKind;
use gridnav_unet::burn::prelude::Device;

/// Where the U-Net computes.
#[derive(clap::Args, Clone, Debug)]
pub struct BackendArgs {
    /// The burn backend: flex (CPU, default), ndarray (CPU, `--features gridnav-unet/ndarray`),
    /// wgpu (Vulkan/Metal/DX12 GPUs, `--features wgpu`) or cuda (NVIDIA, `--features cuda`);
    /// see docs/gpu.md.
    #[arg(long, default_value = "flex", value_parser = BackendKind::parse)]
    pub backend: BackendKind,
    /// GPU indices (`0,1`, or `x4` for `0,1,2,3`); default: the backend's default device.
    /// `train` splits every batch over all of them (data parallel); the other commands run
    /// on one.
    #[arg(long, value_parser = parse_device_list)]
    pub devices: Option<DeviceList>,
}

/// The indices of `--devices` (a newtype, so that clap takes the list as one value).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DeviceList(pub Vec<usize>);

fn parse_device_list(text: &str) -> Result<DeviceList, String> {
    gridnav_unet::parse_devices(text).map(DeviceList)
}

impl Default for BackendArgs {
    fn default() -> Self {
        Self {
            backend: BackendKind::Flex,
            devices: None,
        }
    }
}

impl BackendArgs {
    /// Every device asked for (at least one).
    pub fn devices(&self) -> Result<Vec<Device>> {
        self.backend
            .devices(self.devices.as_ref().map(|d| d.0.as_slice()))
            .map_err(anyhow::Error::msg)
    }

    /// The one device of a command that runs on one.
    pub fn device(&self, command: &str) -> Result<Device> {
        let mut devices = self.devices()?;
        if devices.len() > 1 {
            bail!(
                "`{command}` runs on one device: give `--devices` one index (only `train` splits its work over several)"
            );
        }
        Ok(devices.swap_remove(0))
    }

    /// How a report names the backend: `wgpu` or `cuda [0, 1]`.
    pub fn describe(&self) -> String {
        match &self.devices {
            None => self.backend.name().to_string(),
            Some(d) => format!("{} {:?}", self.backend.name(), d.0),
        }
    }
}
