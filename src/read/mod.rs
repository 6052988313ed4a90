//! The readers of what a session becomes: MCAP recordings with ROS 2
//! messages ([`mcap_source`] on `mcap.rs`, the one MCAP reader, which
//! replay uses too; decoding [`cdr`] by the schemas of
//! [`ros2msg`], aligned on a grid by [`align`] and [`stream`]) and the
//! other labs' tables ([`table_source`]) and C3D files ([`c3d_source`]).
//! The writer of recordings is [`crate::record`].

pub mod align;
pub mod c3d_source;
pub mod cdr;
pub mod live;
pub(crate) mod mcap;
pub mod mcap_source;
pub mod ros2msg;
pub mod ros2types;
pub mod stream;
pub mod table_source;
pub mod type_hash;
