//! `runtime.rt_priority`: a service's thread goes under SCHED_FIFO at the
//! priority asked for, or the service refuses to start with an error that
//! names the key; 0 leaves the normal scheduler. `runtime.cpus`: the thread
//! and those it starts run only on those CPUs; CPUs the computer does not
//! have are refused, naming the key; `[]` leaves the affinity alone.

use uam_config::RuntimeWait;
use uam_runtime::{
    AffinityGuard, RuntimeError, control_path, other_cpus, set_affinity, set_realtime,
};

/// The CPUs the calling thread may run on.
fn affinity() -> Vec<usize> {
    let set = nix::sched::sched_getaffinity(nix::unistd::Pid::from_raw(0)).unwrap();
    (0..nix::sched::CpuSet::count())
        .filter(|&c| set.is_set(c).unwrap_or(false))
        .collect()
}

fn policy() -> (i32, i32) {
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: pid 0 is the calling thread; `param` is a valid out-pointer.
    unsafe {
        let p = libc::sched_getscheduler(0);
        libc::sched_getparam(0, &mut param);
        (p, param.sched_priority)
    }
}

#[test]
fn priority_zero_keeps_the_normal_scheduler() {
    std::thread::spawn(|| {
        let before = policy();
        set_realtime(0).unwrap();
        assert_eq!(policy(), before);
        assert_eq!(before.0, libc::SCHED_OTHER);
    })
    .join()
    .unwrap();
}

#[test]
fn a_priority_puts_the_thread_under_sched_fifo_or_names_the_key() {
    // A thread of its own: the scheduling policy is per thread.
    std::thread::spawn(|| {
        // SAFETY: geteuid has no preconditions.
        let root = unsafe { libc::geteuid() } == 0;
        match set_realtime(3) {
            Ok(()) => {
                assert_eq!(policy(), (libc::SCHED_FIFO, 3));
                // Threads started afterwards inherit it.
                let child = std::thread::spawn(policy).join().unwrap();
                assert_eq!(child, (libc::SCHED_FIFO, 3));
            }
            Err(e @ RuntimeError::RealTime { priority: 3, .. }) => {
                assert!(!root, "root was refused SCHED_FIFO: {e}");
                assert!(e.to_string().contains("runtime.rt_priority = 3"), "{e}");
                assert_eq!(policy().0, libc::SCHED_OTHER);
            }
            Err(e) => panic!("{e}"),
        }
    })
    .join()
    .unwrap();
}

#[test]
fn a_refusal_names_the_key_and_the_ways_out() {
    let e = RuntimeError::RealTime {
        priority: 20,
        source: nix::Error::EPERM,
    };
    let s = e.to_string();
    for want in [
        "runtime.rt_priority = 20",
        "EPERM",
        "CAP_SYS_NICE",
        "LimitRTPRIO=20",
        "runtime.rt_priority = 0",
    ] {
        assert!(s.contains(want), "{want} not in: {s}");
    }
}

#[test]
fn cpus_keep_the_thread_and_its_children_there_and_the_others_are_the_rest() {
    std::thread::spawn(|| {
        let before = affinity();
        set_affinity(&[]).unwrap();
        assert_eq!(affinity(), before);
        let last = *before.last().unwrap() as u16;
        set_affinity(&[last]).unwrap();
        assert_eq!(affinity(), [usize::from(last)]);
        let child = std::thread::spawn(affinity).join().unwrap();
        assert_eq!(child, [usize::from(last)]);
        let rest = other_cpus(&[last]);
        assert!(!rest.contains(&last), "{rest:?}");
        if before.len() > 1 {
            set_affinity(&rest).unwrap();
            assert!(!affinity().contains(&usize::from(last)));
        }
    })
    .join()
    .unwrap();
}

#[test]
fn cpus_the_computer_lacks_are_refused_naming_the_key() {
    std::thread::spawn(|| {
        let before = affinity();
        let e = control_path(&RuntimeWait {
            cpus: vec![1000],
            ..Default::default()
        })
        .unwrap_err();
        assert!(matches!(e, RuntimeError::Affinity { .. }), "{e}");
        let s = e.to_string();
        assert!(s.contains("runtime.cpus = [1000]"), "{s}");
        assert!(s.contains("runtime.cpus = []"), "{s}");
        assert_eq!(affinity(), before, "a refused set changes nothing");
    })
    .join()
    .unwrap();
}

#[test]
fn an_affinity_guard_gives_the_cpus_back() {
    std::thread::spawn(|| {
        let before = affinity();
        let last = *before.last().unwrap() as u16;
        {
            let _g = AffinityGuard::set(&[last]).unwrap();
            assert_eq!(affinity(), [usize::from(last)]);
        }
        assert_eq!(affinity(), before);
        let _none = AffinityGuard::set(&[]).unwrap();
        assert_eq!(affinity(), before);
    })
    .join()
    .unwrap();
}
