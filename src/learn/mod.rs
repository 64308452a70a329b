//! Neural models on tch (libtorch). CPU by default, the GPU when one is present.

pub mod chatemg;
pub mod corpus;
pub mod maml;
pub mod mlp;
pub mod onboard;
pub mod pretrain;
pub mod tokens;

use std::path::Path;
use std::sync::OnceLock;

pub use crate::intent::seeded_torch;

/// libtorch's intra-op threads for a piece of work, as they were again when the guard drops.
/// Judging small batches (TANDEM's 60 × 60 grids through a small CNN) is faster on one thread:
/// between the network's small parallel regions libgomp's idle threads spin, and on the 2-core
/// machine a trial run took 2.3 times as long on two threads as on one (docs/benchmarks.md).
pub struct TorchThreads(());

/// Guards alive, and libtorch's setting before the first of them: guards that overlap (two jobs)
/// restore the setting once, when the last one ends.
static TORCH_THREADS: std::sync::Mutex<(usize, i32)> = std::sync::Mutex::new((0, 0));

impl TorchThreads {
    pub fn set(threads: i32) -> TorchThreads {
        let mut held = TORCH_THREADS.lock().unwrap_or_else(|e| e.into_inner());
        if held.0 == 0 {
            held.1 = tch::get_num_threads();
        }
        held.0 += 1;
        tch::set_num_threads(threads);
        TorchThreads(())
    }
}

impl Drop for TorchThreads {
    fn drop(&mut self) {
        let mut held = TORCH_THREADS.lock().unwrap_or_else(|e| e.into_inner());
        held.0 -= 1;
        if held.0 == 0 {
            tch::set_num_threads(held.1);
        }
    }
}

/// The device models train on: CUDA when available, CPU otherwise.
pub fn default_device() -> tch::Device {
    load_cuda_backend();
    tch::Device::cuda_if_available()
}

/// libtorch's CUDA backend (`libtorch_cuda.so`) is a library nothing references by symbol, so the
/// linker's `--as-needed` drops it and CUDA would always look absent. It is loaded on first use
/// instead of at start-up, so commands that train nothing do not map gigabytes of CUDA libraries.
/// Returns whether the backend is loaded (false with a CPU-only libtorch).
#[allow(unsafe_code)]
pub fn load_cuda_backend() -> bool {
    static LOADED: OnceLock<bool> = OnceLock::new();
    *LOADED.get_or_init(|| {
        let path = Path::new(env!("ORTHOTACT_LIBTORCH_LIB")).join("libtorch_cuda.so");
        if !path.exists() {
            return false;
        }
        let Ok(c_path) = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()) else { return false };
        // SAFETY: a valid NUL-terminated path; the handle is kept for the life of the process.
        let handle = unsafe { libc::dlopen(c_path.as_ptr(), libc::RTLD_NOW | libc::RTLD_GLOBAL) };
        if handle.is_null() {
            tracing::warn!(path = %path.display(), "cannot load libtorch's CUDA backend; training runs on the CPU");
        }
        !handle.is_null()
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_cuda_backend_is_loaded_when_libtorch_has_one() {
        let has_backend = std::path::Path::new(env!("ORTHOTACT_LIBTORCH_LIB")).join("libtorch_cuda.so").exists();
        assert_eq!(super::load_cuda_backend(), has_backend);
        let maps = std::fs::read_to_string("/proc/self/maps").unwrap();
        assert_eq!(maps.contains("libtorch_cuda.so"), has_backend);
        // Without a GPU (as in CI) the choice falls back to the CPU.
        let device = super::default_device();
        assert_eq!(device.is_cuda(), tch::Cuda::is_available());
    }
}
