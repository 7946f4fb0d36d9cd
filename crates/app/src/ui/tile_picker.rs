//! The tile picker: a window with a hillshade of the DEM just opened, where a click places the
//! task space before it flies.

use crate::dialogs::{Files, current_scenario};
use crate::mission::{LiveMission, RewardSettings};
use bevy::asset::RenderAssetUsages;
use bevy::prelude::*;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};
use bevy_egui::{EguiContexts, EguiTextureHandle, egui};
use std::path::PathBuf;
use terrasweep_core::terrain::hillshade::{Hillshade, hillshade};

/// The preview's longer side, pixels.
const PREVIEW_PIXELS: usize = 320;

/// The hillshade of the DEM in the picker, made once per DEM.
pub struct TilePreview {
    path: PathBuf,
    /// Keeps the image alive while egui shows it.
    _image: Handle<Image>,
    texture: egui::TextureId,
}

/// Shows the window while a DEM is open in the picker.
pub fn tile_picker_ui(
    mut contexts: EguiContexts,
    mission: Res<LiveMission>,
    rewards: Res<RewardSettings>,
    mut files: ResMut<Files>,
    mut images: ResMut<Assets<Image>>,
    mut preview: Local<Option<TilePreview>>,
) -> Result {
    // The preview's texture is registered before the context is borrowed.
    let Some(texture) = preview_texture(&mut contexts, &files, &mut images, &mut preview) else {
        return Ok(());
    };
    let ctx = contexts.ctx_mut()?;
    let size_m = mission.env.scenario().terrain.size_m;
    let mut open = true;
    let mut fly = false;
    egui::Window::new("Pick a task space on the DEM")
        .open(&mut open)
        .show(ctx, |ui| {
            let Some(picker) = files.picker.as_mut() else {
                return;
            };
            let (w, h) = (picker.raster.width as f32, picker.raster.height as f32);
            let scale = PREVIEW_PIXELS as f32 / w.max(h);
            let response = ui.add(
                egui::Image::new(egui::load::SizedTexture::new(
                    texture,
                    [w * scale, h * scale],
                ))
                .sense(egui::Sense::click()),
            );
            if response.clicked()
                && let Some(pos) = response.interact_pointer_pos()
            {
                let local = pos - response.rect.min;
                picker.centre = [(local.x / scale) as f64, (local.y / scale) as f64];
            }
            // The task space's square on the preview (turned where the DEM's grid does not run
            // east and north).
            if let Some(corners) = picker.outline_posts(size_m) {
                let on_preview = |[c, r]: [f64; 2]| {
                    response.rect.min + egui::vec2(c as f32 * scale, r as f32 * scale)
                };
                ui.painter().add(egui::Shape::closed_line(
                    corners.map(on_preview).to_vec(),
                    egui::Stroke::new(2.0, egui::Color32::YELLOW),
                ));
            }
            match picker.raster.crs.lonlat_from_xy(picker.centre_crs()) {
                Ok(centre) => ui.label(format!(
                    "{}: centre lon {:.5}, lat {:.5}",
                    picker.path.display(),
                    centre.x,
                    centre.y
                )),
                Err(e) => ui.label(format!("{}: {e}", picker.path.display())),
            };
            ui.label("click the preview to move the task space");
            fly = ui.button("Fly this task space").clicked();
        });
    if fly {
        let s = current_scenario(&mission, &rewards);
        files.fly_picked_tile(s);
    }
    if !open {
        files.picker = None;
    }
    Ok(())
}

/// The picker's preview texture, made when another DEM is open in it; none without a picker.
/// `images` is a `ResMut` so that the assets count as changed only when an image is added.
fn preview_texture(
    contexts: &mut EguiContexts,
    files: &Files,
    images: &mut ResMut<Assets<Image>>,
    preview: &mut Option<TilePreview>,
) -> Option<egui::TextureId> {
    let picker = files.picker.as_ref()?;
    if let Some(p) = preview.as_ref()
        && p.path == picker.path
    {
        return Some(p.texture);
    }
    let image = preview_image(&hillshade(&picker.raster, PREVIEW_PIXELS));
    let handle = images.add(image);
    let texture = contexts.add_image(EguiTextureHandle::Strong(handle.clone()));
    *preview = Some(TilePreview {
        path: picker.path.clone(),
        _image: handle,
        texture,
    });
    Some(texture)
}

/// The hillshade as an opaque grey texture.
fn preview_image(shade: &Hillshade) -> Image {
    let data = shade.grey.iter().flat_map(|&v| [v, v, v, 255]).collect();
    Image::new(
        Extent3d {
            width: shade.width as u32,
            height: shade.height as u32,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        data,
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::default(),
    )
}
