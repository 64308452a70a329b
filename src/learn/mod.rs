//! Neural models on tch (libtorch). The GPU when one is present, the CPU otherwise, or the
//! device the command line's `--device` chose (`choose_device`).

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

/// Where models train and run (`--device`): `auto`, the first GPU libtorch sees or the CPU;
/// `cpu`; `cuda` or `cuda:N`, that GPU or an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeviceChoice {
    Auto,
    Cpu,
    Cuda(usize),
}

impl DeviceChoice {
    pub fn parse(text: &str) -> anyhow::Result<DeviceChoice> {
        Ok(match text {
            "auto" => DeviceChoice::Auto,
            "cpu" => DeviceChoice::Cpu,
            "cuda" => DeviceChoice::Cuda(0),
            other => match other.strip_prefix("cuda:").map(str::parse::<usize>) {
                Some(Ok(n)) if n < 64 => DeviceChoice::Cuda(n),
                _ => anyhow::bail!("--device {other}: auto, cpu, cuda or cuda:N (N the GPU's index)"),
            },
        })
    }

    /// The libtorch device, when this machine has it.
    pub fn device(self) -> anyhow::Result<tch::Device> {
        match self {
            DeviceChoice::Auto => {
                load_cuda_backend();
                Ok(tch::Device::cuda_if_available())
            }
            DeviceChoice::Cpu => Ok(tch::Device::Cpu),
            DeviceChoice::Cuda(n) => {
                let backend = load_cuda_backend();
                let gpus = if backend { tch::Cuda::device_count().max(0) as usize } else { 0 };
                if n >= gpus {
                    let why = if backend { "no driver, or fewer GPUs" } else { "this libtorch has no CUDA backend" };
                    anyhow::bail!("--device cuda:{n}: libtorch sees {gpus} GPU(s) here ({why}); --device cpu or auto");
                }
                Ok(tch::Device::Cuda(n))
            }
        }
    }
}

static CHOSEN: OnceLock<tch::Device> = OnceLock::new();

/// Sets the device every model of this process trains and runs on (the command line's
/// `--device`, before any model exists); an error when the machine lacks it.
pub fn choose_device(choice: DeviceChoice) -> anyhow::Result<tch::Device> {
    let device = choice.device()?;
    if let Some(earlier) = CHOSEN.get()
        && *earlier != device
    {
        anyhow::bail!("the device was already chosen ({earlier:?})");
    }
    Ok(*CHOSEN.get_or_init(|| device))
}

/// The device models train on: the one chosen with `--device`, or CUDA when available and the
/// CPU otherwise.
pub fn default_device() -> tch::Device {
    if let Some(d) = CHOSEN.get() {
        return *d;
    }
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

    #[test]
    fn a_device_is_named_auto_cpu_cuda_or_cuda_n_and_a_missing_gpu_is_refused() {
        use super::DeviceChoice as D;
        assert_eq!(
            ["auto", "cpu", "cuda", "cuda:1"].map(|t| D::parse(t).unwrap()),
            [D::Auto, D::Cpu, D::Cuda(0), D::Cuda(1)]
        );
        for bad in ["gpu", "cuda:", "cuda:x", "cuda:-1", "cuda:99", "CPU"] {
            assert!(D::parse(bad).unwrap_err().to_string().contains(bad), "{bad}");
        }
        assert_eq!(D::Cpu.device().unwrap(), tch::Device::Cpu);
        let gpus = if tch::Cuda::is_available() { tch::Cuda::device_count() as usize } else { 0 };
        let err = D::Cuda(gpus).device().unwrap_err().to_string();
        assert!(err.contains(&format!("libtorch sees {gpus} GPU(s)")), "{err}");
        assert_eq!(D::Auto.device().unwrap().is_cuda(), gpus > 0);
    }
}
