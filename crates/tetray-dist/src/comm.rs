//! The messages distributed rendering needs, behind a small trait: an all-to-all exchange of byte
//! buffers, from which gathers and reductions are built. [`InProcess`] runs the ranks as threads of one
//! process (channels between them), so that partitioning, fragment exchange and compositing are tested
//! without MPI; an MPI communicator implements the same trait.

use std::collections::VecDeque;
use std::sync::mpsc::{channel, Receiver, Sender};

/// A group of ranks that exchange bytes. Every rank calls the collective operations in the same order.
pub trait Communicator {
    /// This rank, in `0..size()`.
    fn rank(&self) -> usize;
    /// The number of ranks.
    fn size(&self) -> usize;
    /// Sends `send[r]` to rank `r` (`send.len() == size()`) and returns what each rank sent to this one,
    /// by sending rank.
    fn all_to_all(&self, send: Vec<Vec<u8>>) -> Vec<Vec<u8>>;

    /// Every rank's `data`, by rank, on every rank.
    fn all_gather(&self, data: Vec<u8>) -> Vec<Vec<u8>> {
        self.all_to_all(vec![data; self.size()])
    }

    /// Every rank's `data`, by rank, on rank 0 (`None` elsewhere).
    fn gather(&self, data: Vec<u8>) -> Option<Vec<Vec<u8>>> {
        let mut send = vec![Vec::new(); self.size()];
        send[0] = data;
        let received = self.all_to_all(send);
        (self.rank() == 0).then_some(received)
    }
}

/// One rank of a group of threads in this process.
pub struct InProcess {
    rank: usize,
    to: Vec<Sender<(usize, Vec<u8>)>>,
    from: Receiver<(usize, Vec<u8>)>,
    /// Messages that arrived early (a rank ahead by one exchange), per sender, in order.
    early: std::cell::RefCell<Vec<VecDeque<Vec<u8>>>>,
}

impl InProcess {
    /// Runs `work` on `size` ranks, each on its own thread with its communicator, and returns their
    /// results by rank. A panic on any rank is passed on.
    ///
    /// ```
    /// use tetray_dist::comm::{Communicator, InProcess};
    ///
    /// let sums = InProcess::run(3, |comm| {
    ///     let all = comm.all_gather(vec![comm.rank() as u8 + 1]);
    ///     all.iter().map(|b| b[0] as u32).sum::<u32>()
    /// });
    /// assert_eq!(sums, [6, 6, 6]);
    /// ```
    pub fn run<T: Send>(size: usize, work: impl Fn(&InProcess) -> T + Sync) -> Vec<T> {
        assert!(size > 0, "a group needs at least one rank");
        let (senders, receivers): (Vec<_>, Vec<_>) = (0..size).map(|_| channel()).unzip();
        std::thread::scope(|scope| {
            let handles: Vec<_> = receivers
                .into_iter()
                .enumerate()
                .map(|(rank, from)| {
                    let comm = InProcess {
                        rank,
                        to: senders.clone(),
                        from,
                        early: std::cell::RefCell::new(vec![VecDeque::new(); size]),
                    };
                    let work = &work;
                    scope.spawn(move || work(&comm))
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect()
        })
    }
}

impl Communicator for InProcess {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.to.len()
    }

    fn all_to_all(&self, send: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        assert_eq!(send.len(), self.size(), "all_to_all needs one buffer per rank");
        for (to, data) in self.to.iter().zip(send) {
            // A rank that has finished (or panicked) no longer listens: its own join reports why.
            let _ = to.send((self.rank, data));
        }
        let mut early = self.early.borrow_mut();
        let mut got: Vec<Option<Vec<u8>>> = early.iter_mut().map(|q| q.pop_front()).collect();
        while got.iter().any(Option::is_none) {
            let (sender, data) = self.from.recv().expect("a rank left the group during an exchange");
            if got[sender].is_none() {
                got[sender] = Some(data);
            } else {
                early[sender].push_back(data);
            }
        }
        got.into_iter().map(|d| d.unwrap_or_default()).collect()
    }
}
