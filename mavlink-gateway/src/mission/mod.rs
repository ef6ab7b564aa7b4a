//! Missions, as PX4 serves them: the stored items ([`items`]), the reference generator that
//! flies between them ([`reference`](mod@reference)) and the executor that walks through them ([`executor`]).
//! The MAVLink side (upload, download, MISSION_CURRENT, modes) is `gateway/mission.rs`.
//! What is served and its limits are listed in `docs/mavlink.md`.

pub mod executor;
pub mod items;
pub mod reference;
#[cfg(test)]
mod sitl_tests;
