//! Compute pipelines with one descriptor set of buffers.

use super::device::Device;
use super::memory::Buffer;
use super::{vkr, GpuError};
use ash::vk;
use std::sync::Arc;

/// A compute pipeline, its layout and one descriptor set.
pub struct Compute {
    device: Arc<Device>,
    set_layout: vk::DescriptorSetLayout,
    pub layout: vk::PipelineLayout,
    pub pipeline: vk::Pipeline,
    pool: vk::DescriptorPool,
    pub set: vk::DescriptorSet,
    kinds: Vec<vk::DescriptorType>,
}

impl Compute {
    /// Builds a pipeline from SPIR-V whose set 0 has `kinds[i]` at binding i.
    pub fn new(device: &Arc<Device>, spirv: &[u8], kinds: &[vk::DescriptorType]) -> Result<Compute, GpuError> {
        Compute::with_push(device, spirv, kinds, 0)
    }

    /// As [`Compute::new`], with `push` bytes of push constants.
    pub fn with_push(
        device: &Arc<Device>,
        spirv: &[u8],
        kinds: &[vk::DescriptorType],
        push: u32,
    ) -> Result<Compute, GpuError> {
        Compute::specialised(device, spirv, kinds, push, &[], vk::PipelineCache::null())
    }

    /// As [`Compute::with_push`], with `spec[i]` as the value of the
    /// shader's specialization constant `constant_id = i` (32-bit ints),
    /// created through `cache` (may be null).
    pub fn specialised(
        device: &Arc<Device>,
        spirv: &[u8],
        kinds: &[vk::DescriptorType],
        push: u32,
        spec: &[u32],
        cache: vk::PipelineCache,
    ) -> Result<Compute, GpuError> {
        let d = &device.raw;
        let words = ash::util::read_spv(&mut std::io::Cursor::new(spirv))
            .map_err(|e| GpuError::Other(format!("bad SPIR-V: {e}")))?;
        let mut c = Compute {
            device: device.clone(),
            set_layout: vk::DescriptorSetLayout::null(),
            layout: vk::PipelineLayout::null(),
            pipeline: vk::Pipeline::null(),
            pool: vk::DescriptorPool::null(),
            set: vk::DescriptorSet::null(),
            kinds: kinds.to_vec(),
        };
        let bindings: Vec<_> = kinds
            .iter()
            .enumerate()
            .map(|(i, k)| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(i as u32)
                    .descriptor_type(*k)
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::COMPUTE)
            })
            .collect();
        // SAFETY (this block): object creation on a live device; every
        // handle is stored in `c` at once, so Drop releases what exists.
        unsafe {
            c.set_layout = d
                .create_descriptor_set_layout(&vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings), None)
                .map_err(vkr("creating a descriptor set layout"))?;
            let layouts = [c.set_layout];
            let ranges = [vk::PushConstantRange { stage_flags: vk::ShaderStageFlags::COMPUTE, offset: 0, size: push }];
            let mut layout_info = vk::PipelineLayoutCreateInfo::default().set_layouts(&layouts);
            if push > 0 {
                layout_info = layout_info.push_constant_ranges(&ranges);
            }
            c.layout = d.create_pipeline_layout(&layout_info, None).map_err(vkr("creating a pipeline layout"))?;
            let module = d
                .create_shader_module(&vk::ShaderModuleCreateInfo::default().code(&words), None)
                .map_err(vkr("creating a shader module"))?;
            let entries: Vec<vk::SpecializationMapEntry> = (0..spec.len())
                .map(|i| vk::SpecializationMapEntry { constant_id: i as u32, offset: 4 * i as u32, size: 4 })
                .collect();
            let data: Vec<u8> = spec.iter().flat_map(|v| v.to_le_bytes()).collect();
            let spec_info = vk::SpecializationInfo::default().map_entries(&entries).data(&data);
            let mut stage = vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::COMPUTE)
                .module(module)
                .name(c"main");
            if !spec.is_empty() {
                stage = stage.specialization_info(&spec_info);
            }
            let info = [vk::ComputePipelineCreateInfo::default().stage(stage).layout(c.layout)];
            let made = d.create_compute_pipelines(cache, &info, None);
            d.destroy_shader_module(module, None);
            c.pipeline = made.map_err(|(_, e)| GpuError::Call { what: "creating a compute pipeline", result: e })?[0];
            let mut sizes: Vec<vk::DescriptorPoolSize> = vec![];
            for k in kinds {
                match sizes.iter_mut().find(|s| s.ty == *k) {
                    Some(s) => s.descriptor_count += 1,
                    None => sizes.push(vk::DescriptorPoolSize { ty: *k, descriptor_count: 1 }),
                }
            }
            c.pool = d
                .create_descriptor_pool(&vk::DescriptorPoolCreateInfo::default().max_sets(1).pool_sizes(&sizes), None)
                .map_err(vkr("creating a descriptor pool"))?;
            c.set = d
                .allocate_descriptor_sets(
                    &vk::DescriptorSetAllocateInfo::default().descriptor_pool(c.pool).set_layouts(&layouts),
                )
                .map_err(vkr("allocating a descriptor set"))?[0];
        }
        Ok(c)
    }

    /// Points binding i at `buffers[i]` (whole buffers).
    pub fn bind(&self, buffers: &[&Buffer]) {
        let infos: Vec<[vk::DescriptorBufferInfo; 1]> = buffers
            .iter()
            .map(|b| [vk::DescriptorBufferInfo { buffer: b.raw, offset: 0, range: vk::WHOLE_SIZE }])
            .collect();
        let writes: Vec<_> = infos
            .iter()
            .enumerate()
            .map(|(i, info)| {
                vk::WriteDescriptorSet::default()
                    .dst_set(self.set)
                    .dst_binding(i as u32)
                    .descriptor_type(self.kinds[i])
                    .buffer_info(info)
            })
            .collect();
        // SAFETY: the set is not in use by pending work (callers wait).
        unsafe { self.device.raw.update_descriptor_sets(&writes, &[]) };
    }

    /// Records push constants, binding the pipeline and its set, and a dispatch.
    pub fn dispatch_push(&self, cmd: vk::CommandBuffer, groups: [u32; 3], push: &[u8]) {
        // SAFETY: recording into a buffer in the recording state; `push`
        // fits the range the layout declares (callers pass that size).
        unsafe {
            self.device.raw.cmd_push_constants(cmd, self.layout, vk::ShaderStageFlags::COMPUTE, 0, push);
        }
        self.dispatch(cmd, groups);
    }

    /// Records binding the pipeline and its set, and a dispatch.
    pub fn dispatch(&self, cmd: vk::CommandBuffer, groups: [u32; 3]) {
        let d = &self.device.raw;
        // SAFETY: recording into a buffer in the recording state.
        unsafe {
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.pipeline);
            d.cmd_bind_descriptor_sets(cmd, vk::PipelineBindPoint::COMPUTE, self.layout, 0, &[self.set], &[]);
            d.cmd_dispatch(cmd, groups[0], groups[1], groups[2]);
        }
    }
}

impl Drop for Compute {
    fn drop(&mut self) {
        let d = &self.device.raw;
        // SAFETY: no pending work uses these (submissions are waited on);
        // destroying null handles is allowed.
        unsafe {
            d.destroy_pipeline(self.pipeline, None);
            d.destroy_descriptor_pool(self.pool, None);
            d.destroy_pipeline_layout(self.layout, None);
            d.destroy_descriptor_set_layout(self.set_layout, None);
        }
    }
}

/// What a cached pipeline is built from: its SPIR-V, the kinds of its
/// set-0 bindings and its push-constant bytes.
pub struct Shader {
    /// A name unique among the shaders (the cache key).
    pub name: &'static str,
    /// The SPIR-V (see `shaders`).
    pub spirv: &'static [u8],
    /// `kinds[i]` is binding i's descriptor type.
    pub kinds: &'static [vk::DescriptorType],
    /// Push-constant bytes (0: none).
    pub push: u32,
}

/// Pipelines built on first use, keyed by shader and specialization
/// constants: a frame builds only what it dispatches (so a shader that
/// needs an optional feature is never built on a device without it).
#[derive(Default)]
pub struct Pipelines {
    map: std::collections::HashMap<(&'static str, Vec<u32>), Compute>,
    /// The pipeline cache they are created through (owned by the backend).
    pub cache: vk::PipelineCache,
    /// Seconds spent creating pipelines so far (kept out of render times).
    pub build_seconds: f64,
    /// Pipelines built since the cache was last saved.
    pub unsaved: usize,
}

impl Pipelines {
    /// Builds `shader` with `spec` unless it is built already.
    pub fn ensure(&mut self, device: &Arc<Device>, shader: &Shader, spec: &[u32]) -> Result<(), GpuError> {
        if let std::collections::hash_map::Entry::Vacant(v) = self.map.entry((shader.name, spec.to_vec())) {
            let start = std::time::Instant::now();
            v.insert(Compute::specialised(device, shader.spirv, shader.kinds, shader.push, spec, self.cache)?);
            self.build_seconds += start.elapsed().as_secs_f64();
            self.unsaved += 1;
        }
        Ok(())
    }

    /// A pipeline [`Pipelines::ensure`] built.
    pub fn get(&self, shader: &Shader, spec: &[u32]) -> Result<&Compute, GpuError> {
        self.map
            .get(&(shader.name, spec.to_vec()))
            .ok_or_else(|| GpuError::Other(format!("pipeline {} was not built", shader.name)))
    }
}
