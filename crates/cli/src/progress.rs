//! A progress bar on stderr (only when it is a terminal): points shaded (the camera's hits,
//! times the lights), trees built, time left; fed by the engine's shared counters.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use linespace_render::Progress;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

pub struct Bar {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Bar {
    pub fn start(quiet: bool, counter: Arc<Progress>, total: u64) -> Bar {
        let stop = Arc::new(AtomicBool::new(false));
        if quiet || !std::io::stderr().is_terminal() {
            return Bar { stop, thread: None };
        }
        let s = stop.clone();
        let thread = std::thread::spawn(move || {
            let pb = ProgressBar::new(total);
            pb.set_style(
                ProgressStyle::with_template("{bar:40} {pos}/{len} points·lights, {msg}  {elapsed} elapsed, {eta} left")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            while !s.load(Ordering::Relaxed) {
                // The engine knows the count once the camera's hits are found (the background
                // is never shaded); until then, the pixels.
                let t = counter.total.load(Ordering::Relaxed);
                if t > 0 {
                    pb.set_length(t);
                }
                pb.set_position(counter.points.load(Ordering::Relaxed));
                pb.set_message(format!("{} trees", counter.trees.load(Ordering::Relaxed)));
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
            pb.finish_and_clear();
        });
        Bar { stop, thread: Some(thread) }
    }

    pub fn finish(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
