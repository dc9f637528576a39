//! The Slurm job array end to end, against a real single-node Slurm started here: the array's
//! shards, merged, equal the unsharded atlas byte for byte.
//!
//! Needs Debian's slurmctld, slurmd and slurm-client and root (as CI has: `.ci/run` installs
//! them and sets PANTOSCOPE_REQUIRE_SLURM=1, so there a missing Slurm fails the test). Elsewhere,
//! without Slurm, the test is ignored with the reason (build.rs).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

struct Slurm {
    conf: PathBuf,
    dir: PathBuf,
}

impl Slurm {
    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn start(dir: &Path) -> Slurm {
        let host =
            String::from_utf8(Command::new("hostname").arg("-s").output().unwrap().stdout).unwrap().trim().to_string();
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        for d in ["state", "spool"] {
            std::fs::create_dir_all(dir.join(d)).unwrap();
        }
        let p = |f: &str| dir.join(f).display().to_string();
        let conf = format!(
            "ClusterName=pantoscope-test\nSlurmctldHost={host}\nSlurmUser=root\nSlurmdUser=root\nAuthType=auth/none\nCredType=cred/none\n\
             StateSaveLocation={}\nSlurmdSpoolDir={}\nSlurmctldPidFile={}\nSlurmdPidFile={}\nSlurmctldLogFile={}\nSlurmdLogFile={}\n\
             ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nJobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\nJobCompType=jobcomp/none\nSchedulerType=sched/builtin\n\
             SelectType=select/cons_tres\nSelectTypeParameters=CR_Core\nReturnToService=2\nMpiDefault=none\nMinJobAge=4\n\
             SchedulerParameters=batch_sched_delay=0\nNodeName={host} CPUs={cpus} State=UNKNOWN\n\
             PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
            p("state"),
            p("spool"),
            p("slurmctld.pid"),
            p("slurmd.pid"),
            p("slurmctld.log"),
            p("slurmd.log"),
        );
        let conf_path = dir.join("slurm.conf");
        std::fs::write(&conf_path, conf).unwrap();
        let s = Slurm { conf: conf_path, dir: dir.to_path_buf() };
        for daemon in ["slurmctld", "slurmd"] {
            let st = s.cmd(daemon).arg("-f").arg(&s.conf).status().unwrap();
            assert!(st.success(), "{daemon} did not start; log:\n{}", s.log(daemon));
        }
        let t = Instant::now();
        loop {
            let out = s.cmd("sinfo").args(["-h", "-N", "-o", "%t"]).output().unwrap();
            if String::from_utf8_lossy(&out.stdout).trim() == "idle" {
                break;
            }
            assert!(
                t.elapsed() < Duration::from_secs(60),
                "the node never became idle; slurmd log:\n{}",
                s.log("slurmd")
            );
            std::thread::sleep(Duration::from_millis(250));
        }
        s
    }

    fn log(&self, daemon: &str) -> String {
        std::fs::read_to_string(self.dir.join(format!("{daemon}.log"))).unwrap_or_default()
    }
}

impl Drop for Slurm {
    fn drop(&mut self) {
        let _ = self.cmd("scontrol").arg("shutdown").status();
        let t = Instant::now();
        for pid_file in ["slurmctld.pid", "slurmd.pid"] {
            if let Ok(pid) = std::fs::read_to_string(self.dir.join(pid_file)) {
                let proc_dir = PathBuf::from(format!("/proc/{}", pid.trim()));
                while proc_dir.exists() && t.elapsed() < Duration::from_secs(20) {
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
        }
    }
}

fn have(program: &str) -> bool {
    Command::new("sh").arg("-c").arg(format!("command -v {program}")).output().is_ok_and(|o| o.status.success())
}

#[test]
#[cfg_attr(
    pantoscope_no_slurm,
    ignore = "Slurm is not installed: apt-get install slurmctld slurmd slurm-client (bash .ci/run does), then cargo clean -p pantoscope"
)]
fn slurm_job_array_shards_merge_to_the_unsharded_atlas() {
    assert!(
        have("slurmctld") && have("slurmd") && have("sbatch"),
        "Slurm is not installed (slurmctld, slurmd, sbatch): install slurmctld slurmd slurm-client"
    );
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let spec = dir.join("s.toml");
    std::fs::write(
        &spec,
        "[atlas]\nname = \"slurm\"\npreset = \"frame-flutter\"\n[[axis]]\nparam = \"mu\"\nfrom = -1.0\nto = 0.2\ncount = 9\n[[axis]]\nparam = \"a_mm\"\nfrom = -20\nto = 20\ncount = 3\n[run]\nt_s = 1.0\ndt_s = 2e-4\n",
    )
    .unwrap();
    let bin = env!("CARGO_BIN_EXE_pantoscope");
    let whole = Command::new(bin)
        .args(["atlas", "s.toml", "--out", "whole", "--backend", "cpu", "--quiet"])
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(whole.status.success(), "{}", String::from_utf8_lossy(&whole.stderr));

    let slurm = Slurm::start(&dir.join("slurm"));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/slurm/atlas-array.sbatch");
    let out = slurm
        .cmd("sbatch")
        .args(["--array=0-3", "--wait", "--chdir"])
        .arg(dir)
        .arg(format!("--export=ALL,SPEC=s.toml,OUT=array,SHARDS=4,BACKEND=cpu,PANTOSCOPE={bin}"))
        .arg(&script)
        .output()
        .unwrap();
    let logs: String = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("pantoscope-atlas-"))
        .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
        .collect();
    assert!(
        out.status.success(),
        "sbatch failed: {}\n{}\njob logs:\n{logs}",
        String::from_utf8_lossy(&out.stderr),
        slurm.log("slurmctld")
    );

    let shards: Vec<String> = (0..4).map(|i| format!("array/shard-{i}")).collect();
    let merged = Command::new(bin)
        .args(["merge", "s.toml"])
        .args(&shards)
        .args(["--out", "merged"])
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(merged.status.success(), "{}", String::from_utf8_lossy(&merged.stderr));
    let a = std::fs::read(dir.join("whole/atlas.csv")).unwrap();
    let b = std::fs::read(dir.join("merged/atlas.csv")).unwrap();
    assert_eq!(
        String::from_utf8_lossy(&a),
        String::from_utf8_lossy(&b),
        "Slurm shards merged equal the unsharded atlas"
    );
    drop(slurm);
}
