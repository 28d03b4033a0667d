//! Timestamp query pools.

use super::device::Device;
use super::{vkr, GpuError};
use ash::vk;
use std::sync::Arc;

/// A pool of timestamp queries.
pub struct Timestamps {
    device: Arc<Device>,
    pool: vk::QueryPool,
    count: u32,
    bits: u32,
}

impl Timestamps {
    /// A pool of `count` timestamps.
    pub fn new(device: &Arc<Device>, count: u32) -> Result<Timestamps, GpuError> {
        Timestamps::with_bits(device, count, device.info.timestamp_bits)
    }

    /// A pool for a queue whose timestamps have `bits` valid bits.
    pub fn with_bits(device: &Arc<Device>, count: u32, bits: u32) -> Result<Timestamps, GpuError> {
        let info = vk::QueryPoolCreateInfo::default().query_type(vk::QueryType::TIMESTAMP).query_count(count);
        // SAFETY: plain object creation on a live device.
        let pool = unsafe { device.raw.create_query_pool(&info, None) }.map_err(vkr("creating a query pool"))?;
        Ok(Timestamps { device: device.clone(), pool, count, bits })
    }

    /// Resets every query from the host (for queues that cannot record a
    /// reset, such as transfer queues); no submission may be using it.
    pub fn reset_host(&self) {
        // SAFETY: hostQueryReset is enabled at device creation; the caller
        // waited for the submissions that used the pool.
        unsafe { self.device.raw.reset_query_pool(self.pool, 0, self.count) };
    }

    /// Records the reset of every query (before the first write).
    pub fn reset(&self, cmd: vk::CommandBuffer) {
        // SAFETY: recording into a buffer in the recording state.
        unsafe { self.device.raw.cmd_reset_query_pool(cmd, self.pool, 0, self.count) };
    }

    /// Records a timestamp after all prior commands reach `stage`.
    pub fn write(&self, cmd: vk::CommandBuffer, index: u32, stage: vk::PipelineStageFlags) {
        // SAFETY: index < count; the pool was reset in this buffer.
        unsafe { self.device.raw.cmd_write_timestamp(cmd, stage, self.pool, index) };
    }

    /// Reads the first `n` timestamps in nanoseconds (after the fence).
    pub fn read_ns(&self, n: u32) -> Result<Vec<f64>, GpuError> {
        let mut raw = vec![0u64; n as usize];
        // SAFETY: the submission that wrote them was waited on.
        unsafe {
            self.device.raw.get_query_pool_results(
                self.pool,
                0,
                &mut raw,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }
        .map_err(vkr("reading timestamps"))?;
        let bits = self.bits;
        let mask = if bits >= 64 { u64::MAX } else { (1u64 << bits) - 1 };
        let period = self.device.info.timestamp_period as f64;
        Ok(raw.into_iter().map(|t| (t & mask) as f64 * period).collect())
    }
}

impl Drop for Timestamps {
    fn drop(&mut self) {
        // SAFETY: no submission using the pool is pending.
        unsafe { self.device.raw.destroy_query_pool(self.pool, None) };
    }
}
