//! Physical device selection (with reasons, as values) and the logical
//! device with its compute queue and memory allocator.

use super::instance::Instance;
use super::{vkr, DeviceChoice, GpuError};
use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use std::mem::ManuallyDrop;
use std::sync::{Arc, Mutex};

/// What `ocray devices` shows of one device.
#[derive(Clone, Debug)]
pub struct DeviceInfo {
    /// Index in enumeration order.
    pub index: usize,
    /// Device name.
    pub name: String,
    /// Discrete, integrated, virtual, CPU or other.
    pub kind: String,
    /// Vulkan API version `major.minor.patch`.
    pub api: String,
    /// Largest storage buffer range, bytes.
    pub max_storage_buffer_range: u64,
    /// Size of the largest device-local memory heap, bytes.
    pub device_local_bytes: u64,
    /// Largest compute work group size (invocations).
    pub max_workgroup_invocations: u32,
    /// Most work groups one dispatch may have along x and y.
    pub max_workgroup_count: [u32; 2],
    /// Nanoseconds per timestamp tick.
    pub timestamp_period: f32,
    /// Timestamp bits on the compute queue (0: no timestamps).
    pub timestamp_bits: u32,
    /// Whether a transfer-only queue family exists.
    pub transfer_queue: bool,
    /// Whether shaders may use float64 (`shaderFloat64`): oblique views
    /// need it for their slice crossings; axis views do not.
    pub shader_float64: bool,
    /// Why ocray cannot use it, if it cannot.
    pub refusal: Option<String>,
    /// `pipelineCacheUUID`: pipeline cache data is valid only for this.
    pub pipeline_cache_uuid: [u8; 16],
    /// PCI vendor id (the pipeline cache header holds it).
    pub vendor_id: u32,
    /// Device id (the pipeline cache header holds it).
    pub device_id: u32,
    compute_family: Option<u32>,
    /// A transfer-only queue family and its timestamp bits.
    transfer_family: Option<(u32, u32)>,
    rank: u32,
    raw: vk::PhysicalDevice,
}

fn kind_name(t: vk::PhysicalDeviceType) -> (&'static str, u32) {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => ("discrete", 0),
        vk::PhysicalDeviceType::INTEGRATED_GPU => ("integrated", 1),
        vk::PhysicalDeviceType::VIRTUAL_GPU => ("virtual", 2),
        vk::PhysicalDeviceType::CPU => ("cpu", 3),
        _ => ("other", 4),
    }
}

/// Lists the devices with their limits and whether ocray can use them.
pub fn list(instance: &Instance) -> Result<Vec<DeviceInfo>, GpuError> {
    // SAFETY: enumeration on a live instance.
    let pds = unsafe { instance.raw.enumerate_physical_devices() }.map_err(vkr("listing devices"))?;
    let mut out = vec![];
    for (index, pd) in pds.into_iter().enumerate() {
        // SAFETY: `pd` comes from this instance.
        let (props, families) = unsafe {
            (
                instance.raw.get_physical_device_properties(pd),
                instance.raw.get_physical_device_queue_family_properties(pd),
            )
        };
        let name = props.device_name_as_c_str().map(|c| c.to_string_lossy().into_owned()).unwrap_or_default();
        let (kind, rank) = kind_name(props.device_type);
        let compute = families.iter().position(|f| f.queue_flags.contains(vk::QueueFlags::COMPUTE));
        let transfer_family = families
            .iter()
            .position(|f| {
                f.queue_flags.contains(vk::QueueFlags::TRANSFER)
                    && !f.queue_flags.intersects(vk::QueueFlags::COMPUTE | vk::QueueFlags::GRAPHICS)
            })
            .map(|i| (i as u32, families[i].timestamp_valid_bits));
        let transfer_queue = transfer_family.is_some();
        let timestamp_bits = compute.map(|i| families[i].timestamp_valid_bits).unwrap_or(0);
        // The Vulkan 1.2 feature struct may be chained only where the device
        // speaks 1.2; an older device is refused below either way.
        let is_12 = vk::api_version_major(props.api_version) > 1 || vk::api_version_minor(props.api_version) >= 2;
        let mut v12 = vk::PhysicalDeviceVulkan12Features::default();
        let (shader_float64, timeline, host_reset) = if is_12 {
            let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut v12);
            // SAFETY: `pd` comes from this instance; `f2` chains live locals.
            unsafe { instance.raw.get_physical_device_features2(pd, &mut f2) };
            (
                f2.features.shader_float64 == vk::TRUE,
                v12.timeline_semaphore == vk::TRUE,
                v12.host_query_reset == vk::TRUE,
            )
        } else {
            // SAFETY: `pd` comes from this instance.
            let f = unsafe { instance.raw.get_physical_device_features(pd) };
            (f.shader_float64 == vk::TRUE, false, false)
        };
        // SAFETY: `pd` comes from this instance.
        let mem = unsafe { instance.raw.get_physical_device_memory_properties(pd) };
        let device_local_bytes = mem.memory_heaps[..mem.memory_heap_count as usize]
            .iter()
            .filter(|h| h.flags.contains(vk::MemoryHeapFlags::DEVICE_LOCAL))
            .map(|h| h.size)
            .max()
            .unwrap_or(0);
        let l = &props.limits;
        let refusal = if compute.is_none() {
            Some("no compute queue".to_string())
        } else if timestamp_bits == 0 {
            Some("no timestamps on the compute queue (timestampValidBits = 0)".to_string())
        } else if l.max_compute_work_group_invocations < 64 {
            Some(format!("maxComputeWorkGroupInvocations {} < 64", l.max_compute_work_group_invocations))
        } else if vk::api_version_minor(props.api_version) < 2 && vk::api_version_major(props.api_version) == 1 {
            Some("Vulkan 1.2 is needed".to_string())
        } else if !timeline {
            Some("no timelineSemaphore feature".to_string())
        } else if !host_reset {
            Some("no hostQueryReset feature".to_string())
        } else {
            None
        };
        out.push(DeviceInfo {
            index,
            name,
            kind: kind.into(),
            api: format!(
                "{}.{}.{}",
                vk::api_version_major(props.api_version),
                vk::api_version_minor(props.api_version),
                vk::api_version_patch(props.api_version)
            ),
            max_storage_buffer_range: l.max_storage_buffer_range as u64,
            device_local_bytes,
            max_workgroup_invocations: l.max_compute_work_group_invocations,
            max_workgroup_count: [l.max_compute_work_group_count[0], l.max_compute_work_group_count[1]],
            timestamp_period: l.timestamp_period,
            timestamp_bits,
            transfer_queue,
            shader_float64,
            refusal,
            pipeline_cache_uuid: props.pipeline_cache_uuid,
            vendor_id: props.vendor_id,
            device_id: props.device_id,
            compute_family: compute.map(|i| i as u32),
            transfer_family,
            rank,
            raw: pd,
        });
    }
    Ok(out)
}

/// Lists the devices of a fresh instance (for `ocray devices`).
pub fn describe_devices() -> Result<Vec<DeviceInfo>, GpuError> {
    let instance = Instance::new(false)?;
    list(&instance)
}

/// Picks a device by `choice`, or says why none fits.
fn select(devices: &[DeviceInfo], choice: &DeviceChoice) -> Result<DeviceInfo, GpuError> {
    let refuse =
        |d: &DeviceInfo| GpuError::Refused { device: d.name.clone(), reason: d.refusal.clone().unwrap_or_default() };
    match choice {
        DeviceChoice::Index(i) => {
            let d = devices.get(*i).ok_or_else(|| {
                GpuError::Unavailable(format!("no device {i}: there are {} (see `ocray devices`)", devices.len()))
            })?;
            if d.refusal.is_some() {
                return Err(refuse(d));
            }
            Ok(d.clone())
        }
        DeviceChoice::Name(n) => {
            let lower = n.to_lowercase();
            let d = devices
                .iter()
                .find(|d| d.name.to_lowercase().contains(&lower))
                .ok_or_else(|| GpuError::Unavailable(format!("no device named like '{n}' (see `ocray devices`)")))?;
            if d.refusal.is_some() {
                return Err(refuse(d));
            }
            Ok(d.clone())
        }
        DeviceChoice::Best => {
            let usable = devices.iter().filter(|d| d.refusal.is_none()).min_by_key(|d| (d.rank, d.index));
            match usable {
                Some(d) => Ok(d.clone()),
                None => match devices.first() {
                    Some(d) => Err(refuse(d)),
                    None => Err(GpuError::Unavailable("no Vulkan device (Debian: mesa-vulkan-drivers)".into())),
                },
            }
        }
    }
}

/// A dedicated transfer queue.
#[derive(Clone, Copy, Debug)]
pub struct Transfer {
    pub family: u32,
    pub queue: vk::Queue,
    pub timestamp_bits: u32,
}

/// A logical device, its compute queue (and transfer queue, where the
/// device has a transfer-only family) and its allocator.
pub struct Device {
    pub instance: Arc<Instance>,
    pub info: DeviceInfo,
    pub raw: ash::Device,
    pub queue: vk::Queue,
    pub family: u32,
    pub transfer: Option<Transfer>,
    pub allocator: ManuallyDrop<Mutex<Allocator>>,
}

impl Device {
    /// Creates the device `choice` picks.
    pub fn new(instance: Arc<Instance>, choice: &DeviceChoice) -> Result<Arc<Device>, GpuError> {
        let devices = list(&instance)?;
        let info = select(&devices, choice)?;
        let family = info.compute_family.ok_or_else(|| GpuError::Other("no compute queue".into()))?;
        let prio = [1.0f32];
        let mut queues = vec![vk::DeviceQueueCreateInfo::default().queue_family_index(family).queue_priorities(&prio)];
        if let Some((tf, _)) = info.transfer_family {
            queues.push(vk::DeviceQueueCreateInfo::default().queue_family_index(tf).queue_priorities(&prio));
        }
        // Timeline semaphores order the slice pipeline's uploads and cells,
        // host query reset serves the transfer queue's timestamps (both
        // core in Vulkan 1.2, where their support is required).
        let mut v12 = vk::PhysicalDeviceVulkan12Features::default().timeline_semaphore(true).host_query_reset(true);
        // float64 where the device has it: the oblique crossings (SPEC 7).
        let features = vk::PhysicalDeviceFeatures::default().shader_float64(info.shader_float64);
        let create =
            vk::DeviceCreateInfo::default().queue_create_infos(&queues).enabled_features(&features).push_next(&mut v12);
        // SAFETY: `info.raw` belongs to `instance`; pointers are to locals.
        let raw = unsafe { instance.raw.create_device(info.raw, &create, None) }.map_err(vkr("creating the device"))?;
        // SAFETY: queue 0 of the families we created.
        let queue = unsafe { raw.get_device_queue(family, 0) };
        let transfer = info.transfer_family.map(|(tf, bits)| Transfer {
            family: tf,
            // SAFETY: as above.
            queue: unsafe { raw.get_device_queue(tf, 0) },
            timestamp_bits: bits,
        });
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: instance.raw.clone(),
            device: raw.clone(),
            physical_device: info.raw,
            debug_settings: Default::default(),
            buffer_device_address: false,
            allocation_sizes: Default::default(),
        })
        .map_err(|e| {
            // SAFETY: nothing was created on the device yet.
            unsafe { raw.destroy_device(None) };
            GpuError::Other(format!("creating the allocator: {e}"))
        })?;
        Ok(Arc::new(Device {
            instance,
            info,
            raw,
            queue,
            family,
            transfer,
            allocator: ManuallyDrop::new(Mutex::new(allocator)),
        }))
    }

    /// Waits until the device is idle (before destroying resources in use).
    pub fn wait_idle(&self) {
        // SAFETY: a live device; failure (device lost) leaves nothing to wait for.
        let _ = unsafe { self.raw.device_wait_idle() };
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        self.wait_idle();
        // SAFETY: every buffer holds an Arc<Device>, so all are freed; the
        // allocator's memory blocks go before the device they belong to.
        unsafe {
            ManuallyDrop::drop(&mut self.allocator);
            self.raw.destroy_device(None);
        }
    }
}

/// Waits for the device to go idle when dropped: declared after a frame's
/// resources, it keeps any error path from freeing them under running work.
pub(crate) struct IdleOnDrop<'a>(pub(crate) &'a Device);

impl Drop for IdleOnDrop<'_> {
    fn drop(&mut self) {
        self.0.wait_idle();
    }
}
