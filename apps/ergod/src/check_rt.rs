//! `ergod --check-rt`: is this machine fit to run the loop with hard deadlines, and
//! if not, what must the lab fix. Facts are gathered once ([`RtFacts::gather`]) and
//! judged by a pure function ([`assess`]) so the judgement is testable.

use std::fmt;
use std::path::Path;

/// Linux capability numbers (linux/capability.h).
const CAP_IPC_LOCK: u32 = 14;
const CAP_SYS_NICE: u32 = 23;

/// What the system says.
#[derive(Debug, Clone, Default)]
pub struct RtFacts {
    /// `uname -v` (contains `PREEMPT_RT` on RT kernels).
    pub uname_version: String,
    /// `uname -r`.
    pub uname_release: String,
    /// `/sys/kernel/realtime` (`1` on PREEMPT_RT), if present.
    pub sys_kernel_realtime: Option<String>,
    /// `/sys/devices/system/cpu/isolated`.
    pub isolated: Option<String>,
    /// `/sys/devices/system/cpu/nohz_full`.
    pub nohz_full: Option<String>,
    /// `/sys/devices/system/cpu/possible`.
    pub possible: Option<String>,
    /// `RLIMIT_MEMLOCK` soft limit, bytes (None = unlimited).
    pub memlock_limit: Option<u64>,
    /// `RLIMIT_RTPRIO` soft limit (None = unlimited).
    pub rtprio_limit: Option<u64>,
    /// Effective capability mask from `/proc/self/status`.
    pub cap_eff: u64,
    /// Effective uid.
    pub euid: u32,
    /// `/proc/sys/kernel/sched_rt_runtime_us`.
    pub sched_rt_runtime_us: Option<i64>,
    /// `(cpu, governor)` for every CPU that has cpufreq.
    pub governors: Vec<(usize, String)>,
    /// Whether this user may write the PM QoS target `/dev/cpu_dma_latency`.
    pub cpu_dma_latency_writable: bool,
}

fn read_trim(p: impl AsRef<Path>) -> Option<String> {
    std::fs::read_to_string(p)
        .ok()
        .map(|s| s.trim().to_string())
}

fn rlimit(res: libc::__rlimit_resource_t) -> Option<u64> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes into the struct we own.
    let rc = unsafe { libc::getrlimit(res, &mut r) };
    if rc != 0 || r.rlim_cur == libc::RLIM_INFINITY {
        None
    } else {
        Some(r.rlim_cur)
    }
}

fn cstr_field(f: &[libc::c_char]) -> String {
    let bytes: Vec<u8> = f
        .iter()
        .take_while(|&&c| c != 0)
        .map(|&c| c as u8)
        .collect();
    String::from_utf8_lossy(&bytes).into_owned()
}

impl RtFacts {
    /// Reads the running system.
    pub fn gather() -> Self {
        // SAFETY: utsname is plain data; uname fills it.
        let mut u: libc::utsname = unsafe { std::mem::zeroed() };
        // SAFETY: valid pointer to our struct.
        let (version, release) = if unsafe { libc::uname(&mut u) } == 0 {
            (cstr_field(&u.version), cstr_field(&u.release))
        } else {
            (String::new(), String::new())
        };
        let cap_eff = std::fs::read_to_string("/proc/self/status")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find_map(|l| l.strip_prefix("CapEff:"))
                    .and_then(|h| u64::from_str_radix(h.trim(), 16).ok())
            })
            .unwrap_or(0);
        let mut governors = Vec::new();
        if let Ok(dir) = std::fs::read_dir("/sys/devices/system/cpu") {
            for e in dir.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                let Some(n) = name
                    .strip_prefix("cpu")
                    .and_then(|n| n.parse::<usize>().ok())
                else {
                    continue;
                };
                if let Some(g) = read_trim(e.path().join("cpufreq/scaling_governor")) {
                    governors.push((n, g));
                }
            }
        }
        governors.sort();
        RtFacts {
            uname_version: version,
            uname_release: release,
            sys_kernel_realtime: read_trim("/sys/kernel/realtime"),
            isolated: read_trim("/sys/devices/system/cpu/isolated"),
            nohz_full: read_trim("/sys/devices/system/cpu/nohz_full"),
            possible: read_trim("/sys/devices/system/cpu/possible"),
            memlock_limit: rlimit(libc::RLIMIT_MEMLOCK),
            rtprio_limit: rlimit(libc::RLIMIT_RTPRIO),
            cap_eff,
            // SAFETY: geteuid cannot fail.
            euid: unsafe { libc::geteuid() },
            sched_rt_runtime_us: read_trim("/proc/sys/kernel/sched_rt_runtime_us")
                .and_then(|s| s.parse().ok()),
            governors,
            cpu_dma_latency_writable: std::ffi::CString::new(ergo_rt_loop::rt::CPU_DMA_LATENCY)
                // SAFETY: a valid NUL-terminated path.
                .map(|p| unsafe { libc::access(p.as_ptr(), libc::W_OK) } == 0)
                .unwrap_or(false),
        }
    }

    fn has_cap(&self, cap: u32) -> bool {
        self.cap_eff & (1u64 << cap) != 0
    }
}

/// Parses a kernel CPU list such as `2-3,6` (empty string = no CPU).
pub fn parse_cpu_list(s: &str) -> Vec<usize> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                    out.extend(a..=b.min(a + 4096));
                }
            }
            None => {
                if let Ok(a) = part.parse() {
                    out.push(a);
                }
            }
        }
    }
    out
}

/// Verdict of one check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Fine.
    Ok,
    /// Works, but latency will suffer.
    Warn,
    /// The loop cannot run with real-time guarantees until fixed.
    Fix,
}

/// One line of the report.
#[derive(Debug, Clone)]
pub struct Finding {
    /// Verdict.
    pub level: Level,
    /// Short topic.
    pub topic: &'static str,
    /// What was found and, unless OK, what to do.
    pub text: String,
}

impl fmt::Display for Finding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let tag = match self.level {
            Level::Ok => "ok  ",
            Level::Warn => "warn",
            Level::Fix => "FIX ",
        };
        write!(f, "[{tag}] {:<14} {}", self.topic, self.text)
    }
}

/// Loop settings the check is made for.
#[derive(Debug, Clone, Copy)]
pub struct RtWanted {
    /// SCHED_FIFO priority.
    pub priority: u8,
    /// Pinned core, if configured.
    pub core: Option<usize>,
}

/// Judges the facts against what the loop needs.
pub fn assess(f: &RtFacts, want: RtWanted) -> Vec<Finding> {
    let mut out = Vec::new();
    let mut push = |level, topic, text: String| out.push(Finding { level, topic, text });

    let rt =
        f.sys_kernel_realtime.as_deref() == Some("1") || f.uname_version.contains("PREEMPT_RT");
    if rt {
        push(
            Level::Ok,
            "kernel",
            format!("PREEMPT_RT ({})", f.uname_release),
        );
    } else {
        let kind = if f.uname_version.contains("PREEMPT_DYNAMIC") {
            "PREEMPT_DYNAMIC"
        } else if f.uname_version.contains("PREEMPT") {
            "PREEMPT"
        } else {
            "non-preemptible"
        };
        push(
            Level::Fix,
            "kernel",
            format!(
                "{} is {kind}, not PREEMPT_RT: install an RT kernel (Debian: linux-image-rt-amd64) \
                 and boot it",
                f.uname_release
            ),
        );
    }

    let isolated = f
        .isolated
        .as_deref()
        .map(parse_cpu_list)
        .unwrap_or_default();
    let nohz = f
        .nohz_full
        .as_deref()
        .map(parse_cpu_list)
        .unwrap_or_default();
    let possible = f
        .possible
        .as_deref()
        .map(parse_cpu_list)
        .unwrap_or_default();
    match want.core {
        Some(c) if !possible.is_empty() && !possible.contains(&c) => push(
            Level::Fix,
            "core",
            format!(
                "loop.core = {c} does not exist on this machine (CPUs {}); choose an isolated CPU",
                f.possible.as_deref().unwrap_or("?")
            ),
        ),
        Some(c) if isolated.contains(&c) => push(
            Level::Ok,
            "core",
            format!(
                "loop.core = {c} is isolated{}",
                if nohz.contains(&c) { " and nohz_full" } else { " (consider nohz_full too)" }
            ),
        ),
        Some(c) => push(
            Level::Fix,
            "core",
            format!(
                "loop.core = {c} is not isolated: boot with isolcpus={c} nohz_full={c} rcu_nocbs={c} \
                 and move IRQs off it (docs/realtime-tuning.md)"
            ),
        ),
        None if isolated.is_empty() => push(
            Level::Fix,
            "core",
            "no isolated CPU and no loop.core: isolate one (isolcpus=N nohz_full=N rcu_nocbs=N) \
             and set [loop] core = N"
                .into(),
        ),
        None => push(
            Level::Warn,
            "core",
            format!(
                "CPUs {} are isolated but [loop] core is not set: set core to one of them",
                f.isolated.as_deref().unwrap_or("")
            ),
        ),
    }

    let root = f.euid == 0;
    if f.has_cap(CAP_IPC_LOCK) || f.memlock_limit.is_none() {
        push(
            Level::Ok,
            "memlock",
            if f.memlock_limit.is_none() {
                "RLIMIT_MEMLOCK unlimited".into()
            } else {
                "CAP_IPC_LOCK held: mlockall is not limited".into()
            },
        );
    } else {
        push(
            Level::Fix,
            "memlock",
            format!(
                "RLIMIT_MEMLOCK is {} KiB and CAP_IPC_LOCK is missing: mlockall(MCL_FUTURE) will fail \
                 once the locked memory grows; set LimitMEMLOCK=infinity (config/ergod.service) or \
                 '@ergod - memlock unlimited' in /etc/security/limits.d/",
                f.memlock_limit.unwrap_or(0) / 1024
            ),
        );
    }

    let prio_ok =
        f.has_cap(CAP_SYS_NICE) || f.rtprio_limit.is_none_or(|l| l >= want.priority as u64);
    if prio_ok {
        push(
            Level::Ok,
            "rtprio",
            if f.has_cap(CAP_SYS_NICE) {
                format!(
                    "CAP_SYS_NICE held{}: SCHED_FIFO {} allowed",
                    if root { " (root)" } else { "" },
                    want.priority
                )
            } else {
                format!(
                    "RLIMIT_RTPRIO {} allows SCHED_FIFO {}",
                    f.rtprio_limit
                        .map(|l| l.to_string())
                        .unwrap_or_else(|| "unlimited".into()),
                    want.priority
                )
            },
        );
    } else {
        push(
            Level::Fix,
            "rtprio",
            format!(
                "RLIMIT_RTPRIO is {} and CAP_SYS_NICE is missing: SCHED_FIFO {} will be refused; set \
                 LimitRTPRIO={} and AmbientCapabilities=CAP_SYS_NICE (config/ergod.service)",
                f.rtprio_limit.unwrap_or(0),
                want.priority,
                want.priority.max(90)
            ),
        );
    }

    match f.sched_rt_runtime_us {
        Some(-1) => push(
            Level::Ok,
            "rt throttling",
            "sched_rt_runtime_us = -1 (off)".into(),
        ),
        Some(us) => push(
            Level::Warn,
            "rt throttling",
            format!(
                "sched_rt_runtime_us = {us}: RT tasks are stopped for {} ms every second if they \
                 never sleep; harmless for a loop that sleeps every cycle, set -1 only with an \
                 isolated core",
                (1_000_000 - us.clamp(0, 1_000_000)) / 1000
            ),
        ),
        None => {}
    }

    if f.cpu_dma_latency_writable {
        push(
            Level::Ok,
            "idle-states",
            format!(
                "{} writable: ergod holds it at 0 µs while it runs",
                ergo_rt_loop::rt::CPU_DMA_LATENCY
            ),
        );
    } else {
        push(
            Level::Warn,
            "idle-states",
            format!(
                "{} not writable by this user: ergod cannot keep idle CPUs out of deep \
                 C-states (tens of µs per wake-up); add a udev rule KERNEL==\"cpu_dma_latency\", \
                 GROUP=\"ergod\", MODE=\"0660\" or limit C-states on the kernel command line",
                ergo_rt_loop::rt::CPU_DMA_LATENCY
            ),
        );
    }

    if f.governors.is_empty() {
        push(
            Level::Warn,
            "governor",
            "no cpufreq (VM or fixed clock): check the BIOS for C-states and turbo on the target"
                .into(),
        );
    } else {
        let bad: Vec<String> = f
            .governors
            .iter()
            .filter(|(cpu, g)| g != "performance" && want.core.is_none_or(|c| c == *cpu))
            .map(|(cpu, g)| format!("cpu{cpu}={g}"))
            .collect();
        if bad.is_empty() {
            push(Level::Ok, "governor", "performance".into());
        } else {
            push(
                Level::Fix,
                "governor",
                format!(
                    "{}: set the performance governor (cpupower frequency-set -g performance) and \
                     disable deep C-states",
                    bad.join(" ")
                ),
            );
        }
    }
    out
}

/// Prints the report; returns whether nothing must be fixed.
pub fn print_report(findings: &[Finding]) -> bool {
    for f in findings {
        println!("{f}");
    }
    let fixes = findings.iter().filter(|f| f.level == Level::Fix).count();
    if fixes == 0 {
        println!("ergod --check-rt: this machine is ready for the real-time loop");
    } else {
        println!(
            "ergod --check-rt: {fixes} item(s) to fix before hard real-time runs (ergod runs \
             anyway only with [loop] allow_non_rt = true)"
        );
    }
    fixes == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rt_box() -> RtFacts {
        RtFacts {
            uname_version: "#1 SMP PREEMPT_RT Debian".into(),
            uname_release: "6.12.0-rt-amd64".into(),
            sys_kernel_realtime: Some("1".into()),
            isolated: Some("3".into()),
            nohz_full: Some("3".into()),
            possible: Some("0-3".into()),
            memlock_limit: None,
            rtprio_limit: Some(90),
            cap_eff: 0,
            euid: 1000,
            sched_rt_runtime_us: Some(-1),
            governors: (0..4).map(|c| (c, "performance".to_string())).collect(),
            cpu_dma_latency_writable: true,
        }
    }

    fn fixes(f: &RtFacts, core: Option<usize>) -> Vec<&'static str> {
        assess(f, RtWanted { priority: 80, core })
            .into_iter()
            .filter(|x| x.level == Level::Fix)
            .map(|x| x.topic)
            .collect()
    }

    #[test]
    fn cpu_lists() {
        assert_eq!(parse_cpu_list("2-3,6"), vec![2, 3, 6]);
        assert_eq!(parse_cpu_list(""), Vec::<usize>::new());
        assert_eq!(parse_cpu_list("0"), vec![0]);
    }

    #[test]
    fn a_tuned_lab_pc_needs_nothing() {
        assert!(fixes(&rt_box(), Some(3)).is_empty());
    }

    #[test]
    fn pm_qos_access_is_reported() {
        let level = |f: &RtFacts| {
            assess(
                f,
                RtWanted {
                    priority: 80,
                    core: Some(3),
                },
            )
            .into_iter()
            .find(|x| x.topic == "idle-states")
            .map(|x| (x.level, x.text))
            .unwrap()
        };
        assert_eq!(level(&rt_box()).0, Level::Ok);
        let mut f = rt_box();
        f.cpu_dma_latency_writable = false;
        let (l, m) = level(&f);
        assert_eq!(l, Level::Warn);
        assert!(
            m.contains("/dev/cpu_dma_latency") && m.contains("udev"),
            "{m}"
        );
    }

    #[test]
    fn each_missing_piece_is_named() {
        let mut f = rt_box();
        f.sys_kernel_realtime = None;
        f.uname_version = "#1 SMP PREEMPT_DYNAMIC".into();
        f.memlock_limit = Some(8 << 20);
        f.rtprio_limit = Some(0);
        f.governors[3].1 = "powersave".into();
        assert_eq!(
            fixes(&f, Some(3)),
            vec!["kernel", "memlock", "rtprio", "governor"]
        );
        // Only the loop's own core's governor matters.
        assert_eq!(
            fixes(&f, Some(2)),
            vec!["kernel", "core", "memlock", "rtprio"]
        );
        assert_eq!(
            fixes(&f, None),
            vec!["kernel", "memlock", "rtprio", "governor"]
        );
        // Capabilities replace the limits.
        f.cap_eff = (1 << CAP_IPC_LOCK) | (1 << CAP_SYS_NICE);
        assert_eq!(fixes(&f, Some(3)), vec!["kernel", "governor"]);
        assert_eq!(fixes(&f, Some(7)), vec!["kernel", "core"]);
    }

    #[test]
    fn report_lines_say_what_to_do() {
        let mut f = rt_box();
        f.isolated = Some(String::new());
        let r = assess(
            &f,
            RtWanted {
                priority: 80,
                core: None,
            },
        );
        let core = r.iter().find(|x| x.topic == "core").unwrap();
        assert_eq!(core.level, Level::Fix);
        assert!(core.to_string().contains("isolcpus"), "{core}");
    }
}
