//! `sgdor summary DIR`: what a dataset holds, read from its `scene.json` files, and (`--graph`)
//! how well the candidate graphs of its clouds cover the true attachments.

use super::manifest::read_manifest;
use super::scene_file::{load_scene, read_scene_file, scene_dir_name};
use crate::graph::recall::{GraphRecall, scene_recall};
use crate::plant::scene::ClassCounts;
use anyhow::Result;
use rayon::prelude::*;
use std::path::Path;

/// Totals over a dataset.
#[derive(Clone, Debug, Default)]
pub struct DatasetSummary {
    /// Scenes in the manifest.
    pub scenes: u32,
    /// Scenes in the train / validation splits.
    pub train: usize,
    /// Validation scenes.
    pub val: usize,
    /// Organs per class, summed.
    pub organs: ClassCounts,
    /// Rejected placement attempts per class, summed.
    pub rejected: ClassCounts,
    /// Dropped organs per class, summed.
    pub dropped: ClassCounts,
    /// Points, summed.
    pub points: u64,
    /// Triangles, summed.
    pub triangles: u64,
}

fn add(a: &mut ClassCounts, b: &ClassCounts) {
    a.stem += b.stem;
    a.leaf += b.leaf;
    a.peduncle += b.peduncle;
    a.fruit += b.fruit;
}

/// Reads the manifest and every scene record of a dataset folder.
pub fn summarize(dir: &Path) -> Result<DatasetSummary> {
    let m = read_manifest(dir)?;
    let mut s =
        DatasetSummary { scenes: m.scenes, train: m.split.train.len(), val: m.split.val.len(), ..Default::default() };
    for i in 0..m.scenes {
        let f = read_scene_file(&dir.join("scenes").join(scene_dir_name(i)))?;
        add(&mut s.organs, &f.stats.placement.accepted);
        add(&mut s.rejected, &f.stats.placement.rejected_attempts);
        add(&mut s.dropped, &f.stats.placement.dropped);
        s.points += f.stats.points as u64;
        s.triangles += f.stats.triangles as u64;
    }
    Ok(s)
}

/// Reads every scene of a dataset and pools the recall of its true attachments among the
/// candidate edges of its cloud ([`crate::graph::recall`]).
pub fn graph_recall(dir: &Path) -> Result<GraphRecall> {
    let m = read_manifest(dir)?;
    let per = (0..m.scenes)
        .into_par_iter()
        .map(|i| {
            let loaded = load_scene(&dir.join("scenes").join(scene_dir_name(i)))?;
            let att: Vec<(u32, u32)> = loaded.file.attachments.iter().map(|a| (a.parent, a.child)).collect();
            Ok(scene_recall(&loaded.cloud, &att))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(GraphRecall::pool(&per))
}

impl DatasetSummary {
    /// A small table for the terminal.
    pub fn table(&self) -> String {
        let n = self.scenes.max(1) as f64;
        let mut out = format!(
            "{} scenes ({} train, {} val), {} points, {} triangles\n",
            self.scenes, self.train, self.val, self.points, self.triangles
        );
        out += "class      organs  per scene  rejected attempts  dropped\n";
        for (name, o, r, d) in [
            ("stem", self.organs.stem, self.rejected.stem, self.dropped.stem),
            ("leaf", self.organs.leaf, self.rejected.leaf, self.dropped.leaf),
            ("peduncle", self.organs.peduncle, self.rejected.peduncle, self.dropped.peduncle),
            ("fruit", self.organs.fruit, self.rejected.fruit, self.dropped.fruit),
        ] {
            out += &format!("{name:<9} {o:>7}  {:>9.1}  {r:>17}  {d:>7}\n", o as f64 / n);
        }
        out
    }
}
