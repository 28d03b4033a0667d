//! Buffers with their memory from gpu-allocator, released in `Drop`.

use super::device::Device;
use super::{vkr, GpuError};
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

/// A buffer and its memory.
pub struct Buffer {
    device: Arc<Device>,
    pub raw: vk::Buffer,
    pub size: u64,
    allocation: Option<Allocation>,
}

impl Buffer {
    /// A buffer of `size` bytes (at least 4) for `usage` in `location`,
    /// used by the compute queue only.
    pub fn new(
        device: &Arc<Device>,
        name: &str,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
    ) -> Result<Buffer, GpuError> {
        Buffer::shared(device, name, size, usage, location, &[])
    }

    /// As [`Buffer::new`], shared by the queue families `families`
    /// (concurrent sharing where they differ, so no ownership transfers).
    pub fn shared(
        device: &Arc<Device>,
        name: &str,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
        families: &[u32],
    ) -> Result<Buffer, GpuError> {
        let size = size.max(4).div_ceil(4) * 4;
        let mut fams: Vec<u32> = families.to_vec();
        fams.sort_unstable();
        fams.dedup();
        let mut info = vk::BufferCreateInfo::default().size(size).usage(usage).sharing_mode(vk::SharingMode::EXCLUSIVE);
        if fams.len() > 1 {
            info = info.sharing_mode(vk::SharingMode::CONCURRENT).queue_family_indices(&fams);
        }
        // SAFETY: a plain buffer on a live device.
        let raw = unsafe { device.raw.create_buffer(&info, None) }.map_err(vkr("creating a buffer"))?;
        // SAFETY: `raw` was just created on this device.
        let requirements = unsafe { device.raw.get_buffer_memory_requirements(raw) };
        let alloc = device.allocator.lock().unwrap_or_else(|e| e.into_inner()).allocate(&AllocationCreateDesc {
            name,
            requirements,
            location,
            linear: true,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        });
        let allocation = match alloc {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: the buffer is unused and unbound.
                unsafe { device.raw.destroy_buffer(raw, None) };
                return Err(GpuError::Other(format!("allocating {size} bytes for {name}: {e}")));
            }
        };
        // SAFETY: memory and offset come from the allocator for these requirements.
        if let Err(e) = unsafe { device.raw.bind_buffer_memory(raw, allocation.memory(), allocation.offset()) } {
            let _ = device.allocator.lock().unwrap_or_else(|e| e.into_inner()).free(allocation);
            // SAFETY: as above.
            unsafe { device.raw.destroy_buffer(raw, None) };
            return Err(GpuError::Call { what: "binding buffer memory", result: e });
        }
        Ok(Buffer { device: device.clone(), raw, size, allocation: Some(allocation) })
    }

    /// The host-visible bytes (CpuToGpu / GpuToCpu buffers).
    pub fn mapped(&mut self) -> Result<&mut [u8], GpuError> {
        self.allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .ok_or_else(|| GpuError::Other("buffer is not host-visible".into()))
    }

    /// Copies `bytes` into a host-visible buffer.
    pub fn write(&mut self, bytes: &[u8]) -> Result<(), GpuError> {
        let m = self.mapped()?;
        if bytes.len() > m.len() {
            return Err(GpuError::Other("write larger than the buffer".into()));
        }
        m[..bytes.len()].copy_from_slice(bytes);
        Ok(())
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        // SAFETY: callers wait for the GPU work using this buffer before
        // dropping it (each submission waits on its fence).
        unsafe { self.device.raw.destroy_buffer(self.raw, None) };
        if let Some(a) = self.allocation.take() {
            let _ = self.device.allocator.lock().unwrap_or_else(|e| e.into_inner()).free(a);
        }
    }
}
