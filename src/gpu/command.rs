//! One-shot command recording and submission with a fence.

use super::device::Device;
use super::{vkr, GpuError};
use ash::vk;
use std::sync::Arc;

/// A command pool with one primary command buffer and a fence.
pub struct Commands {
    device: Arc<Device>,
    pool: vk::CommandPool,
    pub cmd: vk::CommandBuffer,
    fence: vk::Fence,
    pending: bool,
}

impl Commands {
    /// Creates the pool, buffer and fence.
    pub fn new(device: &Arc<Device>) -> Result<Commands, GpuError> {
        let d = &device.raw;
        let info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(device.family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: plain object creation on a live device.
        let pool = unsafe { d.create_command_pool(&info, None) }.map_err(vkr("creating a command pool"))?;
        let alloc = vk::CommandBufferAllocateInfo::default()
            .command_pool(pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool was just created.
        let cmd = match unsafe { d.allocate_command_buffers(&alloc) } {
            Ok(v) => v[0],
            Err(e) => {
                // SAFETY: unused pool.
                unsafe { d.destroy_command_pool(pool, None) };
                return Err(GpuError::Call { what: "allocating a command buffer", result: e });
            }
        };
        // SAFETY: plain object creation.
        let fence = match unsafe { d.create_fence(&vk::FenceCreateInfo::default(), None) } {
            Ok(f) => f,
            Err(e) => {
                // SAFETY: unused pool.
                unsafe { d.destroy_command_pool(pool, None) };
                return Err(GpuError::Call { what: "creating a fence", result: e });
            }
        };
        Ok(Commands { device: device.clone(), pool, cmd, fence, pending: false })
    }

    /// Starts recording (one-time submit).
    pub fn begin(&self) -> Result<(), GpuError> {
        let info = vk::CommandBufferBeginInfo::default().flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: the buffer is not in use (the last submission was waited on).
        unsafe {
            self.device
                .raw
                .reset_command_buffer(self.cmd, vk::CommandBufferResetFlags::empty())
                .map_err(vkr("resetting a command buffer"))?;
            self.device.raw.begin_command_buffer(self.cmd, &info).map_err(vkr("beginning a command buffer"))
        }
    }

    /// Ends recording and submits without waiting; [`Commands::wait`]
    /// must follow before the buffer is recorded again.
    pub fn submit(&mut self) -> Result<(), GpuError> {
        let d = &self.device.raw;
        let cmds = [self.cmd];
        let submit = [vk::SubmitInfo::default().command_buffers(&cmds)];
        // SAFETY: the buffer was recorded by `begin` and the caller; the
        // fence is unsignalled (reset after every wait); `pending` records
        // that it will be signalled.
        unsafe {
            d.end_command_buffer(self.cmd).map_err(vkr("ending a command buffer"))?;
            d.queue_submit(self.device.queue, &submit, self.fence).map_err(vkr("submitting"))?;
        }
        self.pending = true;
        Ok(())
    }

    /// Waits for the last [`Commands::submit`], if any.
    pub fn wait(&mut self) -> Result<(), GpuError> {
        if !self.pending {
            return Ok(());
        }
        self.pending = false;
        let d = &self.device.raw;
        // SAFETY: the fence belongs to this device and was submitted.
        unsafe {
            d.wait_for_fences(&[self.fence], true, u64::MAX).map_err(vkr("waiting for the GPU"))?;
            d.reset_fences(&[self.fence]).map_err(vkr("resetting a fence"))
        }
    }

    /// Ends recording, submits, and waits for completion.
    pub fn submit_and_wait(&mut self) -> Result<(), GpuError> {
        self.submit()?;
        self.wait()
    }
}

impl Drop for Commands {
    fn drop(&mut self) {
        let _ = self.wait();
        // SAFETY: every submission was waited on; the pool frees its buffer.
        unsafe {
            self.device.raw.destroy_fence(self.fence, None);
            self.device.raw.destroy_command_pool(self.pool, None);
        }
    }
}

/// A global memory barrier between two stages (storage buffers only).
pub fn barrier(
    device: &Device,
    cmd: vk::CommandBuffer,
    src: (vk::PipelineStageFlags, vk::AccessFlags),
    dst: (vk::PipelineStageFlags, vk::AccessFlags),
) {
    let mb = [vk::MemoryBarrier::default().src_access_mask(src.1).dst_access_mask(dst.1)];
    // SAFETY: recording into a buffer in the recording state.
    unsafe { device.raw.cmd_pipeline_barrier(cmd, src.0, dst.0, vk::DependencyFlags::empty(), &mb, &[], &[]) };
}
