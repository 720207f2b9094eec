//! Unit tests of `usv_dyn::batch` (here, not in the library, so that `cargo test` does not
//! compile the whole library a second time as a test harness).

use usv_dyn::batch::*;
use usv_dyn::trig::CpuPath;

#[test]
fn auto_path_follows_the_number_of_runs() {
    use CpuPath::*;
    assert_eq!(auto_path(1, Avx512), None);
    assert_eq!(auto_path(2, Avx512), Some(Avx2));
    assert_eq!(auto_path(2, Avx2), Some(Avx2));
    assert_eq!(auto_path(2, Baseline), None);
    assert_eq!(auto_path(3, Avx512), Some(Avx2));
    assert_eq!(auto_path(4, Avx2), Some(Avx2));
    assert_eq!(auto_path(5, Avx512), Some(Avx512));
    assert_eq!(auto_path(5, Avx2), Some(Avx2));
    assert_eq!(auto_path(9, Baseline), None);
}
