//! Which vector instructions the processor offers. The hot loops of the
//! visual step are written as plain, chunked loops that the compiler
//! vectorises; the analysis and its sums, GIST, the renderer, the AOI
//! statistics and the recogniser are each compiled twice, for the x86-64
//! baseline (SSE2, four lanes, no 32-bit integer multiply for the noise
//! hash) and for AVX2 (eight lanes), and the AVX2 build runs when the
//! processor has it (`GLANCE_NO_AVX2` set in the environment keeps the
//! baseline, for measuring it). Both builds do the same operations in the same
//! order (no fused multiply–add), so they give the same numbers bit for bit
//! (a test checks this).

/// Whether the AVX2 build may run here (detected once).
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn avx2() -> bool {
    static AVX2: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *AVX2.get_or_init(|| {
        std::env::var_os("GLANCE_NO_AVX2").is_none() && std::is_x86_feature_detected!("avx2")
    })
}
