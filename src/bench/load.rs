//! Scene loading benchmark: each scene loaded `rounds` times in one process, the scenes in
//! turn within a round (so that the machine's noise falls on all of them alike). The first
//! load of each is reported apart: it pays for what a process does once (page faults on the
//! files, a crate's lazily built tables), which a steady state does not.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

#[derive(Debug, Serialize)]
pub struct LoadReport {
    pub rounds: usize,
    pub scenes: Vec<SceneLoad>,
}

#[derive(Debug, Serialize)]
pub struct SceneLoad {
    pub scene: String,
    pub first_s: f64,
    pub best_s: f64,
    pub median_s: f64,
}

/// Loads every scene `rounds` times (at least once) with `load`, the command line's loader
/// (this module does not know file formats); what it returns is dropped untimed.
pub fn run<T, E>(scenes: &[PathBuf], rounds: usize, load: impl Fn(&Path) -> Result<T, E>) -> Result<LoadReport, E> {
    let mut times = vec![Vec::with_capacity(rounds); scenes.len()];
    for _ in 0..rounds.max(1) {
        for (s, t) in scenes.iter().zip(&mut times) {
            let t0 = Instant::now();
            let scene = load(s)?;
            t.push(t0.elapsed().as_secs_f64());
            drop(scene);
        }
    }
    let scenes = scenes
        .iter()
        .zip(times)
        .map(|(s, t)| {
            let mut sorted = t.clone();
            sorted.sort_by(f64::total_cmp);
            SceneLoad {
                scene: s.display().to_string(),
                first_s: t[0],
                best_s: sorted[0],
                median_s: sorted[sorted.len() / 2],
            }
        })
        .collect();
    Ok(LoadReport { rounds: rounds.max(1), scenes })
}

impl std::fmt::Display for LoadReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "scene loading, {} rounds (ms: first load, best, median)", self.rounds)?;
        for s in &self.scenes {
            writeln!(f, "  {:>9.3} {:>9.3} {:>9.3}  {}", s.first_s * 1e3, s.best_s * 1e3, s.median_s * 1e3, s.scene)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scene_is_loaded_every_round_in_turn() {
        let order = std::cell::RefCell::new(Vec::new());
        let scenes = [PathBuf::from("a"), PathBuf::from("b")];
        let r = run(&scenes, 3, |p| {
            order.borrow_mut().push(p.display().to_string());
            Ok::<_, ()>(())
        })
        .unwrap();
        assert_eq!(order.into_inner(), ["a", "b", "a", "b", "a", "b"]);
        assert_eq!(r.scenes.len(), 2);
        assert!(r.scenes.iter().all(|s| s.best_s <= s.median_s && s.scene.len() == 1));
    }

    #[test]
    fn a_failed_load_is_the_report() {
        let r = run(&[PathBuf::from("x")], 2, |_| Err::<(), _>("bad"));
        assert_eq!(r.unwrap_err(), "bad");
    }
}
