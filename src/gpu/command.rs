//! One-shot command recording and submission with a fence.

use super::device::Device;
use super::{vkr, GpuError};
use ash::vk;
use std::sync::Arc;

/// A command pool with one primary command buffer and a fence, for one
/// queue.
pub struct Commands {
    device: Arc<Device>,
    queue: vk::Queue,
    pool: vk::CommandPool,
    pub cmd: vk::CommandBuffer,
    fence: vk::Fence,
    pending: bool,
}

impl Commands {
    /// Creates the pool, buffer and fence for the compute queue.
    pub fn new(device: &Arc<Device>) -> Result<Commands, GpuError> {
        Commands::on(device, device.family, device.queue)
    }

    /// Creates the pool, buffer and fence for `queue` of `family`.
    pub fn on(device: &Arc<Device>, family: u32, queue: vk::Queue) -> Result<Commands, GpuError> {
        let d = &device.raw;
        let info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(family)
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
        Ok(Commands { device: device.clone(), queue, pool, cmd, fence, pending: false })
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
        self.submit_sync(&[], &[])
    }

    /// As [`Commands::submit`], first waiting on timeline semaphore values
    /// (at the given stages) and then signalling others.
    pub fn submit_sync(
        &mut self,
        waits: &[(vk::Semaphore, u64, vk::PipelineStageFlags)],
        signals: &[(vk::Semaphore, u64)],
    ) -> Result<(), GpuError> {
        let d = &self.device.raw;
        let cmds = [self.cmd];
        let wait_sems: Vec<vk::Semaphore> = waits.iter().map(|w| w.0).collect();
        let wait_vals: Vec<u64> = waits.iter().map(|w| w.1).collect();
        let wait_stages: Vec<vk::PipelineStageFlags> = waits.iter().map(|w| w.2).collect();
        let sig_sems: Vec<vk::Semaphore> = signals.iter().map(|s| s.0).collect();
        let sig_vals: Vec<u64> = signals.iter().map(|s| s.1).collect();
        let mut timeline = vk::TimelineSemaphoreSubmitInfo::default()
            .wait_semaphore_values(&wait_vals)
            .signal_semaphore_values(&sig_vals);
        let submit = [vk::SubmitInfo::default()
            .command_buffers(&cmds)
            .wait_semaphores(&wait_sems)
            .wait_dst_stage_mask(&wait_stages)
            .signal_semaphores(&sig_sems)
            .push_next(&mut timeline)];
        // SAFETY: the buffer was recorded by `begin` and the caller; the
        // fence is unsignalled (reset after every wait); the semaphores are
        // live timeline semaphores of this device. `pending` records that
        // the fence will be signalled.
        unsafe {
            d.end_command_buffer(self.cmd).map_err(vkr("ending a command buffer"))?;
            d.queue_submit(self.queue, &submit, self.fence).map_err(vkr("submitting"))?;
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

/// A timeline semaphore, destroyed in `Drop`.
pub struct Timeline {
    device: Arc<Device>,
    pub raw: vk::Semaphore,
}

impl Timeline {
    /// A timeline semaphore starting at 0.
    pub fn new(device: &Arc<Device>) -> Result<Timeline, GpuError> {
        let mut kind =
            vk::SemaphoreTypeCreateInfo::default().semaphore_type(vk::SemaphoreType::TIMELINE).initial_value(0);
        let info = vk::SemaphoreCreateInfo::default().push_next(&mut kind);
        // SAFETY: plain object creation on a live device (timeline
        // semaphores enabled at device creation).
        let raw = unsafe { device.raw.create_semaphore(&info, None) }.map_err(vkr("creating a timeline semaphore"))?;
        Ok(Timeline { device: device.clone(), raw })
    }
}

impl Drop for Timeline {
    fn drop(&mut self) {
        // SAFETY: every submission using it was waited on (the command
        // buffers' fences) before the frame's semaphores are dropped.
        unsafe { self.device.raw.destroy_semaphore(self.raw, None) };
    }
}
