//! One frame's scene: the step files of each series (blended for a linear time map),
//! the camera and light keyframes at the frame's time, and the command-line overrides.

use super::{FrameSteps, Plan, SequenceArgs};
use crate::scene::{Camera, Light, Scene};

/// Builds frame `fs`'s scene: the step files, the blend, camera, lights, overrides.
pub fn build_frame(plan: &Plan, args: &SequenceArgs, fs: &FrameSteps) -> Result<Scene, String> {
    let with_step = |step: i64, surfaces: bool| -> Result<Scene, String> {
        let mut spec = plan.spec.clone();
        spec.sequence = None;
        for (v, series) in spec.volumes.iter_mut().zip(&plan.patterns) {
            if let Some((_, found)) = series {
                v.file = found[&step].clone();
            }
        }
        if !surfaces {
            // The second step of a blend gives its media only: no surfaces, so neither a
            // sign to find nor visibility outputs of its own.
            spec.surfaces.clear();
            spec.quads.clear();
            spec.legibility = None;
            spec.visibility = None;
        }
        Scene::build(spec, &plan.scene_path).map_err(|e| e.to_string())
    };
    let mut scene = with_step(fs.a, true)?;
    if let Some((b, w)) = fs.b {
        let other = with_step(b, false)?;
        scene.inputs.extend(other.inputs.iter().cloned());
        for (n, series) in plan.patterns.iter().enumerate() {
            if series.is_none() {
                continue;
            }
            let (ma, mb) = (&scene.media[n], &other.media[n]);
            let density = crate::volume::blend(&ma.density, &mb.density, w)
                .map_err(|e| format!("frame {}: {e}", fs.frame))?;
            let emission = match (&ma.emission, &mb.emission) {
                (Some(ea), Some(eb)) => Some(crate::medium::Emission {
                    grid: crate::volume::blend(&ea.grid, &eb.grid, w)
                        .map_err(|e| format!("frame {}: {e}", fs.frame))?,
                    scale: ea.scale,
                }),
                _ => None,
            };
            scene.media[n] = crate::medium::Medium::new(
                format!(
                    "{} ({:.3}·step {} + {:.3}·step {b})",
                    ma.name,
                    1.0 - w,
                    fs.a,
                    w
                ),
                density,
                ma.sigma_t_scale,
                ma.sigma_s_scale,
                ma.g,
                emission,
            );
        }
    }
    // Camera.
    let c = scene.camera.clone();
    let (w, h) = args.resolution.unwrap_or((c.width, c.height));
    let (pos, look, fov) = match &plan.camera {
        Some(path) => path.at(fs.frame as f64),
        None => (c.position, c.look_at, c.fov.to_degrees()),
    };
    scene.camera = Camera::new(pos, look, c.up, fov, w, h, c.filter)
        .map_err(|e| format!("frame {}: camera: {e}", fs.frame))?;
    scene.check_memory()?;
    // Lights.
    for t in &plan.lights {
        let (p, i) = t.at(fs.frame as f64);
        match &mut scene.lights.lights[t.light] {
            Light::Point {
                position,
                intensity,
                ..
            }
            | Light::Spot {
                position,
                intensity,
                ..
            } => {
                if let Some(p) = p {
                    *position = p;
                }
                if let Some(i) = i {
                    *intensity = i;
                }
            }
            Light::Sun { irradiance, .. } if p.is_none() => {
                if let Some(i) = i {
                    *irradiance = i;
                }
            }
            _ => {
                return Err(format!(
                    "sequence.light: light {} cannot be animated this way (position and intensity for point and spot lights, intensity for a sun)",
                    t.light
                ));
            }
        }
    }
    if !plan.lights.is_empty() {
        // Light selection follows the animated intensities.
        scene.lights.finalize(&scene.surfaces);
    }
    if let Some(n) = args.spp {
        scene.settings.spp = n;
    }
    if let Some(s) = args.seed {
        scene.settings.seed = s;
    }
    if plan.vary_seed {
        scene.settings.seed = scene.settings.seed.wrapping_add(fs.frame as u64);
    }
    if let Some(t) = args.threads {
        scene.settings.threads = Some(t);
    }
    scene.output.exr = plan.output.path_for(fs.frame).expect("numbered output");
    Ok(scene)
}
