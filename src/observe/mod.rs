//! Stage 3b: observations as a robot sees them (docs/design.md#observations).
//!
//! Pinhole RGB-D cameras look at a scene; per pixel the first organ surface gives a depth and
//! an instance; a stereo noise model, range and incidence limits decide what is measured; the
//! measured pixels of all views are back-projected, fused per instance at the cloud's voxel
//! size and segmented (ground-truth or noisy instances). Labels stay those of the complete
//! geometry; consumers see the observed cloud only.
//!
//! * [`camera`]: intrinsics, presets (`d405`, `d435`), poses, `cameras.json`.
//! * [`views`]: the view sets `aisle`, `query` and view files.
//! * [`render`]: first hits per pixel with the labels' rasteriser.
//! * [`noise`]: valid pixels and stereo depth noise (flying pixels optional).
//! * [`fuse`]: back-projection and per-organ voxel fusion.
//! * [`segment`]: `gt` and `noisy` instance segmentation, the instance → organ mapping.
//! * [`images`]: 16-bit depth and instance PNGs.
//! * [`run`]: one scene's observation and `sgdor observe` over a dataset.
//! * [`posed`]: observing a scene whose organs moved (closed-loop episodes), the finger masked.

pub mod camera;
pub mod fuse;
pub mod images;
pub mod noise;
pub mod posed;
pub mod render;
pub mod run;
pub mod segment;
pub mod views;

pub use camera::{CameraPreset, CameraSet, Intrinsics, Sensor, View, ViewSource};
pub use noise::NoiseConfig;
pub use run::{
    ObservationMapping, ObservationSummary, ObserveOptions, ObserveReport, ObserveSettings, SceneObservation,
    observe_dataset, observe_dataset_with, observe_scene,
};
pub use segment::{NoisyRates, Segmentation};
pub use views::ViewSet;
