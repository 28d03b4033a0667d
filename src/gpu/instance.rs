//! The Vulkan loader, instance, and the validation layer's messenger.

use super::{vkr, GpuError};
use ash::vk;
use std::ffi::{c_void, CStr};
use std::sync::Mutex;

const VALIDATION: &CStr = c"VK_LAYER_KHRONOS_validation";

/// Messages of warning or error severity from the validation layer.
#[derive(Default)]
pub struct Messages(Mutex<Vec<String>>);

impl Messages {
    /// Takes the messages gathered so far.
    pub fn take(&self) -> Vec<String> {
        std::mem::take(&mut *self.0.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

/// An instance with, when validating, a messenger counting messages.
pub struct Instance {
    /// Keeps the loader library loaded while the instance lives.
    _entry: ash::Entry,
    pub raw: ash::Instance,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    /// Boxed so the callback's pointer stays valid while the messenger lives.
    pub messages: Box<Messages>,
}

unsafe extern "system" fn on_message(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    let bad = vk::DebugUtilsMessageSeverityFlagsEXT::WARNING | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR;
    if severity.intersects(bad) && !user.is_null() && !data.is_null() {
        // SAFETY: `user` is the `Messages` box owned by the Instance, which
        // outlives the messenger; `data` is valid for this call (Vulkan spec).
        let (messages, data) = unsafe { (&*(user as *const Messages), &*data) };
        let text = if data.p_message.is_null() {
            "(no message)".to_string()
        } else {
            // SAFETY: p_message is a NUL-terminated string for this call.
            unsafe { CStr::from_ptr(data.p_message) }.to_string_lossy().into_owned()
        };
        messages.0.lock().unwrap_or_else(|e| e.into_inner()).push(format!("{severity:?}: {text}"));
    }
    vk::FALSE
}

impl Instance {
    /// Loads Vulkan and creates an instance; `validate` enables the Khronos
    /// validation layer with synchronization validation.
    pub fn new(validate: bool) -> Result<Instance, GpuError> {
        // SAFETY: loading the system Vulkan loader; its symbols are used
        // only through ash's typed wrappers.
        let entry = unsafe { ash::Entry::load() }
            .map_err(|e| GpuError::Unavailable(format!("cannot load the Vulkan loader: {e}")))?;
        if validate {
            // SAFETY: plain enumeration call.
            let layers = unsafe { entry.enumerate_instance_layer_properties() }.map_err(vkr("listing layers"))?;
            let found = layers.iter().any(|l| l.layer_name_as_c_str().ok() == Some(VALIDATION));
            if !found {
                return Err(GpuError::Unavailable(
                    "--validate needs VK_LAYER_KHRONOS_validation (Debian: vulkan-validationlayers)".into(),
                ));
            }
        }
        let app = vk::ApplicationInfo::default()
            .application_name(c"ocray")
            .engine_name(c"ocray")
            .api_version(vk::API_VERSION_1_2);
        let layers = if validate { vec![VALIDATION.as_ptr()] } else { vec![] };
        let exts = if validate { vec![ash::ext::debug_utils::NAME.as_ptr()] } else { vec![] };
        let enables = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
        let mut features = vk::ValidationFeaturesEXT::default().enabled_validation_features(&enables);
        let messages = Box::<Messages>::default();
        let severity = vk::DebugUtilsMessageSeverityFlagsEXT::WARNING | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR;
        let types = vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
            | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
            | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE;
        let user = &*messages as *const Messages as *mut c_void;
        let mut debug_info = vk::DebugUtilsMessengerCreateInfoEXT::default()
            .message_severity(severity)
            .message_type(types)
            .pfn_user_callback(Some(on_message))
            .user_data(user);
        let mut info = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&layers)
            .enabled_extension_names(&exts);
        if validate {
            info = info.push_next(&mut features).push_next(&mut debug_info);
        }
        // SAFETY: every pointer in `info` refers to locals alive for the call.
        let raw = unsafe { entry.create_instance(&info, None) }.map_err(|r| match r {
            // No driver is the machine's set-up, not an internal fault.
            vk::Result::ERROR_INCOMPATIBLE_DRIVER | vk::Result::ERROR_INITIALIZATION_FAILED => GpuError::Unavailable(
                format!("no Vulkan driver found ({r}): install mesa-vulkan-drivers (lavapipe) or use --backend cpu"),
            ),
            r => vkr("creating the instance")(r),
        })?;
        let debug = if validate {
            let du = ash::ext::debug_utils::Instance::new(&entry, &raw);
            // A fresh create-info: the one above is chained into the
            // instance's pNext list and so carries a pNext of its own.
            let messenger_info = vk::DebugUtilsMessengerCreateInfoEXT::default()
                .message_severity(severity)
                .message_type(types)
                .pfn_user_callback(Some(on_message))
                .user_data(user);
            // SAFETY: the user data is the boxed Messages we keep.
            match unsafe { du.create_debug_utils_messenger(&messenger_info, None) } {
                Ok(m) => Some((du, m)),
                Err(e) => {
                    // SAFETY: nothing else was created from this instance yet.
                    unsafe { raw.destroy_instance(None) };
                    return Err(GpuError::Call { what: "creating the debug messenger", result: e });
                }
            }
        } else {
            None
        };
        Ok(Instance { _entry: entry, raw, debug, messages })
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: the device (which holds an Arc to this instance) is gone;
        // the messenger is destroyed before its instance.
        unsafe {
            if let Some((du, m)) = self.debug.take() {
                du.destroy_debug_utils_messenger(m, None);
            }
            self.raw.destroy_instance(None);
        }
    }
}
