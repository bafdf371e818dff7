//! The [`Communicator`] over MPI (rsmpi, behind the `mpi` feature): an all-to-all of the buffers' sizes,
//! then one `MPI_Alltoallv` of their bytes.

use crate::comm::Communicator as Group;
use mpi::datatype::{Partition, PartitionMut};
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::Count;

/// A group of MPI processes (usually `MPI_COMM_WORLD`, from [`Mpi::world`]).
pub struct Mpi {
    comm: SimpleCommunicator,
}

impl Mpi {
    /// MPI initialised and its world communicator; `None` if MPI was initialised already. Keep the
    /// returned universe alive until the program ends: dropping it finalises MPI.
    pub fn world() -> Option<(mpi::environment::Universe, Mpi)> {
        let universe = mpi::initialize()?;
        let comm = universe.world();
        Some((universe, Mpi { comm }))
    }

    /// Ends every rank of the group with `code` (a rank that fails alone would leave the others waiting).
    pub fn abort(&self, code: i32) -> ! {
        self.comm.abort(code)
    }
}

impl Group for Mpi {
    fn rank(&self) -> usize {
        self.comm.rank() as usize
    }

    fn size(&self) -> usize {
        self.comm.size() as usize
    }

    fn all_to_all(&self, send: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        let n = self.size();
        assert_eq!(send.len(), n, "all_to_all needs one buffer per rank");
        // MPI counts are C ints: a buffer of 2 GiB or more cannot go in one message.
        let count = |len: usize| Count::try_from(len).expect("a message of 2 GiB or more to one rank");
        let send_counts: Vec<Count> = send.iter().map(|b| count(b.len())).collect();
        let mut recv_counts = vec![0 as Count; n];
        self.comm.all_to_all_into(&send_counts[..], &mut recv_counts[..]);
        let offsets = |counts: &[Count]| {
            let mut at = 0 as Count;
            counts
                .iter()
                .map(|&c| {
                    let d = at;
                    at = at.checked_add(c).expect("2 GiB or more in one exchange");
                    d
                })
                .collect::<Vec<Count>>()
        };
        let (send_displs, recv_displs) = (offsets(&send_counts), offsets(&recv_counts));
        // Never an empty buffer: an empty Vec<u8>'s pointer is 1, which OpenMPI reads as MPI_IN_PLACE.
        let mut flat: Vec<u8> = send.concat();
        flat.push(0);
        let total: usize = recv_counts.iter().map(|&c| c as usize).sum();
        let mut recv = vec![0u8; total + 1];
        {
            let partition = Partition::new(&flat[..], &send_counts[..], &send_displs[..]);
            let mut into = PartitionMut::new(&mut recv[..], &recv_counts[..], &recv_displs[..]);
            self.comm.all_to_all_varcount_into(&partition, &mut into);
        }
        recv_displs.iter().zip(&recv_counts).map(|(&d, &c)| recv[d as usize..(d + c) as usize].to_vec()).collect()
    }
}
