pub mod histogram;
pub mod patterns;
