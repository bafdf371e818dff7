//! tetray-view (doc being written)

pub mod assets;
pub mod encode;
pub mod model;
pub mod protocol;
pub mod scheduler;
#[cfg(feature = "server")]
pub mod server;

pub use model::{Model, ModelError};
pub use protocol::{Limits, Outgoing, Session, Sink};
#[cfg(feature = "server")]
pub use server::{serve, Server, ServerConfig};
