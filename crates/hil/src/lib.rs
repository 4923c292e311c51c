//! Hardware in the loop: a physical QCar joins the same lease table as simulated cars.
//! `agent` is its lease agent; `link` and `protocol` reach the car (the lab's HTTP
//! service, leaseway's own on-car agent, its datagrams sealed by `auth`); `emulator` stands in for a car in tests and
//! demos; `netem` is a lossy, slow loopback proxy to test the links under bad networks;
//! `perceive` runs the real detector on the car's own frames while it drives;
//! `intersection` serves and referees an intersection of physical cars alone (`referee`).
#![deny(missing_docs)]

pub mod agent;
pub mod auth;
pub mod emulator;
pub mod frame;
pub mod http;
pub mod intersection;
pub mod link;
pub mod netem;
pub mod perceive;
pub mod protocol;
pub mod referee;
