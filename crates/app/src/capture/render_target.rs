//! What the app renders into: the graphics probe, Bevy's plugins for a window or for none, and
//! the offscreen image.

use crate::{AppOptions, LaunchOptions, RenderMode};
use bevy::app::ScheduleRunnerPlugin;
use bevy::log::LogPlugin;
use bevy::prelude::*;
use bevy::render::RenderPlugin;
use bevy::render::render_resource::TextureFormat;
use bevy::window::{ExitCondition, WindowResolution};
use bevy::winit::WinitPlugin;
use std::time::Duration;

/// What the graphics probe found.
#[derive(Debug, Clone)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    /// A CPU rasteriser such as lavapipe: cheaper settings (no MSAA, no shadows).
    pub software: bool,
}

/// Looks for a graphics adapter before Bevy does, so a machine without one gets a clear error
/// instead of a panic deep in the renderer.
pub fn probe_graphics() -> anyhow::Result<AdapterSummary> {
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = bevy::tasks::block_on(
        instance.request_adapter(&wgpu::RequestAdapterOptions::default()),
    )
    .map_err(|e| {
        anyhow::anyhow!(
            "no graphics adapter found ({e}): install a GPU driver, or Mesa's Vulkan software \
                 renderer (Debian: apt-get install libvulkan1 mesa-vulkan-drivers; \
                 `bash scripts/run` installs it)"
        )
    })?;
    let info = adapter.get_info();
    Ok(AdapterSummary {
        name: info.name,
        backend: format!("{:?}", info.backend),
        software: info.device_type == wgpu::DeviceType::Cpu,
    })
}

/// A window needs a display server.
pub fn check_display() -> anyhow::Result<()> {
    let has = |var: &str| std::env::var_os(var).is_some_and(|v| !v.is_empty());
    if has("DISPLAY") || has("WAYLAND_DISPLAY") {
        return Ok(());
    }
    anyhow::bail!(
        "no display to open a window on (neither DISPLAY nor WAYLAND_DISPLAY is set); run it under \
         a desktop or xvfb-run, or take a headless snapshot: terrasweep app --render offscreen \
         --out shot.png"
    )
}

/// Bevy's plugins for a windowed or an offscreen run.
pub fn add_render_plugins(app: &mut App, options: &AppOptions, adapter: &AdapterSummary) {
    let offscreen = options.render == RenderMode::Offscreen;
    // Scripted runs want complete frames at once; interactive ones compile in the background.
    let synchronous = offscreen || options.frames.is_some() || options.record.is_some();
    let window = (!offscreen).then(|| Window {
        title: "terrasweep".into(),
        resolution: WindowResolution::new(options.size.x, options.size.y),
        ..default()
    });
    let plugins = DefaultPlugins
        .set(WindowPlugin {
            primary_window: window,
            exit_condition: if offscreen {
                ExitCondition::DontExit
            } else {
                ExitCondition::OnPrimaryClosed
            },
            ..default()
        })
        .set(RenderPlugin {
            synchronous_pipeline_compilation: synchronous,
            ..default()
        })
        .set(LogPlugin {
            // winit warns of what Xvfb lacks (XSETTINGS, a screen size in mm): nothing to act on.
            filter: "warn,wgpu=error,naga=warn,bevy_render=error,bevy_egui=error,winit=error"
                .into(),
            ..default()
        });
    if offscreen {
        app.add_plugins(plugins.disable::<WinitPlugin>())
            .add_plugins(ScheduleRunnerPlugin::run_loop(Duration::ZERO));
    } else {
        app.add_plugins(plugins);
    }
    app.insert_resource(ClearColor(Color::srgb(0.53, 0.68, 0.82)));
    if adapter.software {
        app.insert_resource(SoftwareRendering);
    }
}

/// Rendering on the CPU: the scene keeps to cheap settings.
#[derive(Resource, Debug, Clone, Copy)]
pub struct SoftwareRendering;

/// The image the offscreen camera renders into.
#[derive(Resource, Debug, Clone)]
pub struct OffscreenTarget(pub Handle<Image>);

pub(super) fn create_offscreen_target(
    mut commands: Commands,
    options: Res<LaunchOptions>,
    mut images: ResMut<Assets<Image>>,
) {
    if options.0.render != RenderMode::Offscreen {
        return;
    }
    let size = options.0.size;
    let image = Image::new_target_texture(size.x, size.y, TextureFormat::Rgba8UnormSrgb, None);
    commands.insert_resource(OffscreenTarget(images.add(image)));
}
