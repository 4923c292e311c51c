//! The threading the paper argues for (section 4.2): sensor reads never wait on
//! inference. Frames go through a one-slot mailbox: the sensor thread overwrites what
//! the detector has not taken yet (counted as dropped), and the detector thread always
//! works on the newest frame. A slow detector lowers the detection rate; it never
//! stalls the 100 Hz control loop or the lidar.

use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

struct Slot<T> {
    frame: Option<T>,
    closed: bool,
    offered: u64,
    dropped: u64,
}

/// The sensor side of a one-slot mailbox.
pub struct Mailbox<T> {
    inner: Arc<(Mutex<Slot<T>>, Condvar)>,
}

impl<T> Clone for Mailbox<T> {
    fn clone(&self) -> Self {
        Mailbox {
            inner: self.inner.clone(),
        }
    }
}

impl<T: Send + 'static> Mailbox<T> {
    /// An empty mailbox.
    pub fn new() -> Mailbox<T> {
        Mailbox {
            inner: Arc::new((
                Mutex::new(Slot {
                    frame: None,
                    closed: false,
                    offered: 0,
                    dropped: 0,
                }),
                Condvar::new(),
            )),
        }
    }

    /// Puts a frame in, replacing one not yet taken. Never blocks on the consumer.
    pub fn offer(&self, frame: T) {
        let (m, cv) = &*self.inner;
        let mut s = m.lock().unwrap_or_else(|p| p.into_inner());
        s.offered += 1;
        if s.frame.replace(frame).is_some() {
            s.dropped += 1;
        }
        cv.notify_one();
    }

    /// Waits for the newest frame; None once closed and empty.
    pub fn take(&self) -> Option<T> {
        let (m, cv) = &*self.inner;
        let mut s = m.lock().unwrap_or_else(|p| p.into_inner());
        loop {
            if let Some(f) = s.frame.take() {
                return Some(f);
            }
            if s.closed {
                return None;
            }
            s = cv.wait(s).unwrap_or_else(|p| p.into_inner());
        }
    }

    /// No more frames: the worker ends after the last one.
    pub fn close(&self) {
        let (m, cv) = &*self.inner;
        m.lock().unwrap_or_else(|p| p.into_inner()).closed = true;
        cv.notify_all();
    }

    /// (offered, dropped) so far.
    pub fn counts(&self) -> (u64, u64) {
        let s = self.inner.0.lock().unwrap_or_else(|p| p.into_inner());
        (s.offered, s.dropped)
    }

    /// Runs `work` on each newest frame in a thread of its own, until closed.
    pub fn spawn_worker<F: FnMut(T) + Send + 'static>(&self, mut work: F) -> JoinHandle<()> {
        let me = self.clone();
        std::thread::spawn(move || {
            while let Some(f) = me.take() {
                work(f);
            }
        })
    }
}

impl<T: Send + 'static> Default for Mailbox<T> {
    fn default() -> Self {
        Mailbox::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;

    #[test]
    fn a_stuck_detector_drops_frames_and_never_blocks_the_sensor() {
        let mb: Mailbox<u32> = Mailbox::new();
        let (started_tx, started_rx) = mpsc::channel();
        let (release_tx, release_rx) = mpsc::channel::<()>();
        let (done_tx, done_rx) = mpsc::channel();
        let worker = mb.spawn_worker(move |f| {
            started_tx.send(f).unwrap();
            if f == 1 {
                release_rx.recv().unwrap(); // the detector is stuck on frame 1
            }
            done_tx.send(f).unwrap();
        });
        mb.offer(1);
        assert_eq!(started_rx.recv().unwrap(), 1);
        // While it is stuck, the sensor goes on: 99 frames, none waits.
        for f in 2..=100 {
            mb.offer(f);
        }
        assert_eq!(mb.counts(), (100, 98), "frames 2..=99 were replaced unseen");
        release_tx.send(()).unwrap();
        // The detector's next frame is the newest, not the oldest.
        assert_eq!(done_rx.recv().unwrap(), 1);
        assert_eq!(started_rx.recv().unwrap(), 100);
        mb.close();
        worker.join().unwrap();
    }
}
