//! Unit tests of single modules, through the public API.

mod batch;
mod guidance;
mod guidance_los;
mod guidance_path;
mod real;
mod reference;
mod task;
mod trig;
