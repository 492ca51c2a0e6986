//! Logs end to end: interoperability with the Python ROS 2 tools, damaged logs, and the audit
//! on sessions of known geometry.

use std::path::{Path, PathBuf};
use std::process::Command;

use hrc_core::bag::msg::{
    Float64MultiArray, Header, JointState, MultiArrayDimension, PointCloud2, PointField, SafetyStateMsg, TaskEventMsg,
    Time, VoxelGridMsg, Xyz,
};
use hrc_core::bag::{Bag, BagWriter, Filter, WriteSettings};
use hrc_core::safety::SsmParams;
use hrc_tests::{json, python, run, stderr, temp_dir, workspace_root};

fn header(t_ns: u64, frame: &str) -> Header {
    Header { stamp: Time::from_ns(t_ns as i64), frame_id: frame.into() }
}

const UR_JOINTS: [&str; 6] =
    ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"];

/// A bag with one message of every type hrc writes, and what each holds.
fn every_type(path: &Path) {
    let mut w = BagWriter::create(path, WriteSettings { chunk_size: 4096 }).unwrap();
    for k in 0..20u64 {
        let t = 1_000_000_000 + 10_000_000 * k;
        w.write(
            "/joint_states",
            t,
            &JointState {
                header: header(t, "base"),
                name: UR_JOINTS.iter().map(|s| s.to_string()).collect(),
                position: vec![0.1 * k as f64; 6],
                velocity: vec![-0.5; 6],
                effort: vec![],
            },
        )
        .unwrap();
    }
    let t = 1_050_000_000;
    w.write(
        "/rs4/voxels",
        t,
        &VoxelGridMsg {
            header: header(t, "cell"),
            origin: Xyz { x: -1.0, y: 0.5, z: 0.0 },
            resolution: 0.25,
            size: [2, 3, 1],
            cells: vec![0, 5, 9, 13, 2, 6],
        },
    )
    .unwrap();
    w.write(
        "/replay/safety",
        t,
        &SafetyStateMsg {
            header: header(t, "cell"),
            v_max: 0.75,
            n_rh: Xyz { x: 0.0, y: 1.0, z: 0.0 },
            distance: 1.6,
            stop: true,
        },
    )
    .unwrap();
    w.write(
        "/replay/events",
        t,
        &TaskEventMsg {
            header: header(t, ""),
            task_id: "3".into(),
            actor: "robot".into(),
            kind: 2,
            payload: String::new(),
        },
    )
    .unwrap();
    w.write(
        "/replay/scaling",
        t,
        &Float64MultiArray {
            dim: vec![MultiArrayDimension { label: "field".into(), size: 5, stride: 5 }],
            data_offset: 0,
            data: vec![0.5, 1.25, 1.0, 0.3, 0.7],
        },
    )
    .unwrap();
    let xyz = |x: f32, y: f32, z: f32, label: u8| {
        [x.to_le_bytes().as_slice(), &y.to_le_bytes(), &z.to_le_bytes(), &[label]].concat()
    };
    let fields = ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(i, n)| PointField { name: n.to_string(), offset: 4 * i as u32, datatype: 7, count: 1 })
        .chain([PointField { name: "label".into(), offset: 12, datatype: 2, count: 1 }])
        .collect();
    w.write(
        "/replay/human_points",
        t,
        &PointCloud2 {
            header: header(t, "cell"),
            height: 1,
            width: 2,
            fields,
            is_bigendian: false,
            point_step: 13,
            row_step: 26,
            data: [xyz(1.0, 2.0, 0.5, 1), xyz(-1.0, 0.0, 1.5, 1)].concat(),
            is_dense: true,
        },
    )
    .unwrap();
    w.finish().unwrap();
}

#[test]
fn bags_written_by_hrc_decode_in_rosbags_and_mcap() {
    let Some(py) = python() else { return };
    let dir = temp_dir("interop-read");
    let bag = dir.join("every.mcap");
    every_type(&bag);
    let out =
        Command::new(&py).arg(workspace_root().join("tests/python/interop.py")).arg("read").arg(&bag).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows: Vec<serde_json::Value> =
        String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    for reader in ["rosbags", "mcap"] {
        let of = |topic: &str| rows.iter().filter(|r| r["reader"] == reader && r["topic"] == topic).collect::<Vec<_>>();
        let js = of("/joint_states");
        assert_eq!(js.len(), 20, "{reader}");
        assert_eq!(js[3]["msg"]["header"]["frame_id"], "base");
        assert_eq!(js[3]["msg"]["name"][5], "wrist_3_joint");
        assert!((js[3]["msg"]["position"][0].as_f64().unwrap() - 0.3).abs() < 1e-12, "{reader}: {}", js[3]);
        assert_eq!(js[19]["log_time"], 1_190_000_000u64);
        let v = &of("/rs4/voxels")[0]["msg"];
        assert_eq!(
            (v["size_x"].as_u64(), v["size_y"].as_u64(), v["size_z"].as_u64()),
            (Some(2), Some(3), Some(1)),
            "{reader}: {v}"
        );
        assert_eq!(v["cells"], "0005090d0206", "{reader}");
        assert_eq!(v["resolution"], 0.25);
        assert_eq!(v["origin"]["y"], 0.5);
        let s = &of("/replay/safety")[0]["msg"];
        assert_eq!(
            (s["v_max"].as_f64(), s["distance"].as_f64(), s["stop"].as_bool()),
            (Some(0.75), Some(1.6), Some(true)),
            "{reader}"
        );
        assert_eq!(s["n_rh"]["y"], 1.0);
        let e = &of("/replay/events")[0]["msg"];
        assert_eq!(
            (e["task_id"].as_str(), e["actor"].as_str(), e["kind"].as_u64()),
            (Some("3"), Some("robot"), Some(2)),
            "{reader}"
        );
        let f = &of("/replay/scaling")[0]["msg"];
        assert_eq!(f["data"], serde_json::json!([0.5, 1.25, 1.0, 0.3, 0.7]), "{reader}");
        assert_eq!(f["layout"]["dim"][0]["label"], "field");
        let p = &of("/replay/human_points")[0]["msg"];
        assert_eq!((p["width"].as_u64(), p["point_step"].as_u64()), (Some(2), Some(13)), "{reader}");
        assert_eq!(p["fields"][3]["name"], "label");
    }
    assert!(rows.iter().filter(|r| r["reader"] == "mcap").all(|r| r["profile"] == "ros2"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bags_from_other_writers_yield_exactly_the_messages_written() {
    let Some(py) = python() else { return };
    let dir = temp_dir("interop-write");
    let out = Command::new(&py)
        .arg(workspace_root().join("tests/python/interop.py"))
        .arg("write")
        .arg(&*dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
    let expected: Vec<(String, u64, String)> = manifest["messages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            (
                m["topic"].as_str().unwrap().to_owned(),
                m["log_time"].as_u64().unwrap(),
                m["data"].as_str().unwrap().to_owned(),
            )
        })
        .collect();
    let bags = manifest["bags"].as_array().unwrap();
    assert!(bags.len() >= 20, "every variant: {}", bags.len());
    let hex = |b: &[u8]| b.iter().map(|x| format!("{x:02x}")).collect::<String>();
    for name in bags {
        let path = dir.join(name.as_str().unwrap());
        let bag = Bag::open(&path).unwrap();
        let mut msgs = bag.messages(Filter::default());
        let got: Vec<(String, u64, String)> =
            msgs.by_ref().map(|m| (m.channel.topic.clone(), m.log_time_ns, hex(&m.data))).collect();
        assert!(msgs.problems().is_empty(), "{name}: {:?}", msgs.problems());
        assert_eq!(got.len(), expected.len(), "{name}");
        assert!(got == expected, "{name}: messages differ");
    }
    // The rosbag2 directory, through the binary.
    let split = dir.join("rosbags_split");
    let o = run(&["info", split.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["storage"], "rosbag2");
    assert_eq!(v["files"].as_array().unwrap().len(), 2);
    assert_eq!(v["message_count"], expected.len() as u64);
    let o = run(&["audit", split.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(json(&o)["joint_states"], 300);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A static UR10e at q0 with robot cells at its base, and a human block, in 5 cm maps.
fn session(path: &Path, human_cell_x: u32, q_dot: [f64; 6], recorded_v_max: Option<f64>) {
    let res = 0.05f32;
    let size = [120u32, 60, 40];
    let origin = Xyz { x: -1.5, y: -1.5, z: 0.0 };
    let mut w = BagWriter::create(path, WriteSettings::default()).unwrap();
    let idx = |x: u32, y: u32, z: u32| (x + size[0] * (y + size[1] * z)) as usize;
    for k in 0..2000u64 {
        let t = 1_000_000_000 + 2_000_000 * k;
        if k % 33 == 0 {
            let mut cells = vec![0u8; (size[0] * size[1] * size[2]) as usize];
            // Robot cells: a 10 cm column at the origin (cells 30..32 in x and y).
            for z in 0..10 {
                for y in 30..32 {
                    for x in 30..32 {
                        cells[idx(x, y, z)] = 9;
                    }
                }
            }
            // The human: a block from cell human_cell_x on.
            for z in 0..30 {
                for y in 26..36 {
                    for x in human_cell_x..(human_cell_x + 6).min(size[0]) {
                        cells[idx(x, y, z)] = 5;
                    }
                }
            }
            w.write(
                "/rs4/voxels",
                t,
                &VoxelGridMsg { header: header(t, "cell"), origin, resolution: res, size, cells },
            )
            .unwrap();
            if let Some(v_max) = recorded_v_max {
                // What a recorded safety layer said, a millisecond after the map.
                let t = t + 1_000_000;
                w.write(
                    "/rs4/safety",
                    t,
                    &SafetyStateMsg {
                        header: header(t, "cell"),
                        v_max,
                        n_rh: Xyz { x: 1.0, y: 0.0, z: 0.0 },
                        distance: 1.8,
                        stop: false,
                    },
                )
                .unwrap();
            }
        }
        let q = [0.0, -1.57, 0.0, -1.57, 0.0, 0.0];
        w.write(
            "/joint_states",
            t,
            &JointState {
                header: header(t, ""),
                name: UR_JOINTS.iter().map(|s| s.to_string()).collect(),
                position: q.to_vec(),
                velocity: q_dot.to_vec(),
                effort: vec![],
            },
        )
        .unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn audit_of_a_static_robot_gives_eq15_and_no_violation() {
    let dir = temp_dir("audit-static");
    let bag = dir.join("static.mcap");
    session(&bag, 67, [0.0; 6], Some(1.3762));
    let csv = dir.join("timeline.csv");
    let o = run(&["audit", bag.to_str().unwrap(), "--csv", csv.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    // Robot cell centres at x = -1.5 + 31.5 * 0.05 = 0.075, the human's nearest at 1.875 (+-1 cell).
    let d = v["min_distance_m"].as_f64().unwrap();
    assert!((d - 1.8).abs() < 1e-6, "{d}");
    assert_eq!(v["violations"]["count"], 0);
    assert_eq!(v["joint_states"], 2000);
    // The recorded bound (rounded to 1e-4) against the recomputed one.
    let rec = &v["recorded_safety"];
    assert_eq!(rec["messages"], v["frames"]);
    let diff = rec["max_abs_diff_mps"].as_f64().unwrap();
    assert!(diff < 1e-4 && diff > 0.0, "{diff}");
    assert_eq!(rec["stop_disagreements"], 0);
    assert!(v["frames"].as_u64().unwrap() >= 60);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t_s,distance_m,v_max_mps,v_rh_mps,margin_mps,stop"));
    let row: Vec<&str> = lines.nth(100).unwrap().split(',').collect();
    let (d, v_max): (f64, f64) = (row[1].parse().unwrap(), row[2].parse().unwrap());
    assert!((d - 1.8).abs() < 1e-6);
    assert!((v_max - SsmParams::default().v_max_mps(d)).abs() < 1e-12, "{v_max}");
    assert!((v_max - 1.3762).abs() < 1e-4, "Eq. 15 at 1.8 m by hand: sqrt(11.500225) - 2.015");
    assert_eq!(row[3].parse::<f64>().unwrap(), 0.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn audit_of_a_robot_driven_at_the_human_counts_violations() {
    let dir = temp_dir("audit-fast");
    let bag = dir.join("fast.mcap");
    // At q = (0, -pi/2, 0, -pi/2, 0, 0) the arm stands up; turning the shoulder lift sweeps the
    // upright arm along +x (the joint axis is -y), towards the human 1.45 m away, at about
    // 1.4 m/s at the flange.
    session(&bag, 60, [0.0, -1.0, 0.0, 0.0, 0.0, 0.0], None);
    let o = run(&["audit", bag.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    let bound = SsmParams::default().v_max_mps(1.45);
    assert!(v["violations"]["count"].as_u64().unwrap() > 1000, "{v}");
    let worst = v["violations"]["worst_mps"].as_f64().unwrap();
    assert!(worst < 0.0 && worst > -3.0, "{worst} with a bound of {bound}");
    assert!(v["violations"]["duration_s"].as_f64().unwrap() > 3.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn audit_needs_maps_and_names_the_topic() {
    let dir = temp_dir("audit-nomaps");
    let bag = dir.join("joints.mcap");
    let mut w = BagWriter::create(&bag, WriteSettings::default()).unwrap();
    w.write("/joint_states", 1, &JointState::default()).unwrap();
    w.finish().unwrap();
    let o = run(&["audit", bag.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "a log without maps is the input to fix");
    assert!(stderr(&o).contains("/rs4/voxels") && stderr(&o).contains("joints.mcap"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A log whose every chunk is damaged has no map to audit: refused naming the damage (exit 2),
/// as a replay refuses it, not audited as a run of no frames.
#[test]
fn audit_of_a_log_whose_maps_are_all_lost_names_the_damage() {
    let dir = temp_dir("audit-lost");
    let good = dir.join("good.mcap");
    session(&good, 67, [0.0; 6], None);
    let mut bytes = std::fs::read(&good).unwrap();
    let chunks: Vec<_> = records(&bytes).into_iter().filter(|r| r.1 == 0x06).collect();
    assert!(chunks.len() > 1, "{chunks:?}");
    for (at, _, len) in chunks {
        bytes[at + 9 + len - 10] ^= 0x55;
    }
    let lost = dir.join("lost.mcap");
    std::fs::write(&lost, &bytes).unwrap();
    let o = run(&["audit", lost.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("lost.mcap") && stderr(&o).contains("could not be read"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The records of an MCAP file: (offset, opcode, length).
fn records(b: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= b.len() {
        let len = u64::from_le_bytes(b[pos + 1..pos + 9].try_into().unwrap()) as usize;
        out.push((pos, b[pos], len));
        pos += 9 + len;
    }
    out
}

fn small_session(dir: &Path) -> PathBuf {
    let bag = dir.join("s.mcap");
    let mut w = BagWriter::create(&bag, WriteSettings { chunk_size: 8192 }).unwrap();
    for k in 0..3000u64 {
        let t = 1_000_000 * k;
        w.write(
            "/joint_states",
            t,
            &JointState {
                header: header(t, ""),
                name: UR_JOINTS.iter().map(|s| s.to_string()).collect(),
                position: vec![k as f64 * 1e-3; 6],
                velocity: vec![0.0; 6],
                effort: vec![],
            },
        )
        .unwrap();
    }
    w.finish().unwrap();
    bag
}

#[test]
fn damaged_logs_are_reported_and_read_past() {
    let dir = temp_dir("damaged");
    let good = std::fs::read(small_session(&dir)).unwrap();
    let count = |o: &std::process::Output| json(o)["message_count"].as_u64().unwrap();
    let kinds = |o: &std::process::Output| -> Vec<String> {
        let v = json(o);
        let problems = v["problems"].as_array().unwrap();
        for p in problems {
            assert!(p["file"].is_string() && p["detail"].is_string() && p["lost"].is_u64(), "{p}");
        }
        problems.iter().map(|p| p["kind"].as_str().unwrap().to_owned()).collect()
    };

    // Truncated: what is before the cut is read, exit 3.
    let cut = dir.join("truncated.mcap");
    std::fs::write(&cut, &good[..good.len() / 2]).unwrap();
    let o = run(&["info", cut.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(3));
    assert!(stderr(&o).contains("truncated.mcap") && stderr(&o).contains("truncated"), "{}", stderr(&o));
    assert_eq!(kinds(&o), ["truncated"], "{}", stderr(&o));
    let n = count(&o);
    assert!(n > 500 && n < 3000, "{n}");

    // A bad byte in the second chunk: that chunk is skipped, the others read.
    let chunks: Vec<_> = records(&good).into_iter().filter(|r| r.1 == 0x06).collect();
    assert!(chunks.len() > 3);
    let mut bad = good.clone();
    let (at, _, len) = chunks[1];
    bad[at + 9 + len - 10] ^= 0x55;
    let crc = dir.join("badchunk.mcap");
    std::fs::write(&crc, &bad).unwrap();
    let o = run(&["info", crc.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(3));
    assert!(stderr(&o).contains(&format!("chunk at byte {at}")), "{}", stderr(&o));
    assert_eq!(kinds(&o), ["chunk_not_decompressible"], "{}", stderr(&o));
    let n = count(&o);
    assert!(
        n < 3000 && n > 3000 - 3000 / chunks.len() as u64 * 2,
        "{n} of 3000 with one of {} chunks lost",
        chunks.len()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A file written with the mcap crate directly, for what hrc's own writer never produces.
fn raw_bag(path: &Path, schema: &str, messages: &[(u64, Vec<u8>)], topic: &str, type_name: &str) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new().profile("ros2").create(f).unwrap();
    let s = w.add_schema(type_name, "ros2msg", schema.as_bytes()).unwrap();
    let c = w.add_channel(s, topic, "cdr", &Default::default()).unwrap();
    for (i, (t, data)) in messages.iter().enumerate() {
        w.write_to_known_channel(
            &mcap::records::MessageHeader { channel_id: c, sequence: i as u32, log_time: *t, publish_time: *t },
            data,
        )
        .unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn bad_schemas_undecodable_messages_and_disorder_are_named() {
    use hrc_core::bag::msg::RosMessage;
    let dir = temp_dir("bad-content");
    let def = hrc_core::bag::msg::definition("sensor_msgs/msg/JointState").unwrap();
    let js = |t: u64| {
        JointState {
            header: header(t, ""),
            name: UR_JOINTS.iter().map(|s| s.to_string()).collect(),
            position: vec![0.0; 6],
            velocity: vec![0.0; 6],
            effort: vec![],
        }
        .encode()
    };
    let map = VoxelGridMsg {
        header: header(5, "cell"),
        resolution: 0.1,
        size: [1, 1, 1],
        cells: vec![0],
        ..VoxelGridMsg::default()
    }
    .encode();

    // Out of order.
    let p = dir.join("disorder.mcap");
    raw_bag(&p, &def, &[(10, js(10)), (30, js(30)), (20, js(20))], "/joint_states", "sensor_msgs/msg/JointState");
    let o = run(&["info", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(3));
    assert!(
        stderr(&o).contains("disorder.mcap")
            && stderr(&o).contains("/joint_states")
            && stderr(&o).contains("out of time order"),
        "{}",
        stderr(&o)
    );
    let v = json(&run(&["info", p.to_str().unwrap(), "--json"]));
    assert_eq!(v["problems"][0]["kind"], "out_of_order", "{v}");
    assert_eq!(v["problems"].as_array().unwrap().len(), 1, "{v}");

    // A map topic whose schema does not parse, and joint states that do not decode. With no
    // other map, nothing can be audited: refused naming both (exit 2), as a replay refuses it.
    let bad_schema_log = |name: &str, topic: &str, good_maps: bool| {
        let p = dir.join(name);
        let f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
        let mut w = mcap::WriteOptions::new().profile("ros2").create(f).unwrap();
        let s1 = w.add_schema("hrc_msgs/msg/VoxelGrid", "ros2msg", b"this is not a schema at all").unwrap();
        let c1 = w.add_channel(s1, topic, "cdr", &Default::default()).unwrap();
        let s2 = w.add_schema("sensor_msgs/msg/JointState", "ros2msg", def.as_bytes()).unwrap();
        let c2 = w.add_channel(s2, "/joint_states", "cdr", &Default::default()).unwrap();
        let h = |c, t| mcap::records::MessageHeader { channel_id: c, sequence: 0, log_time: t, publish_time: t };
        w.write_to_known_channel(&h(c1, 5), &map).unwrap();
        if good_maps {
            let grid = hrc_core::bag::msg::definition("hrc_msgs/msg/VoxelGrid").unwrap();
            let s3 = w.add_schema("hrc_msgs/msg/VoxelGrid", "ros2msg", grid.as_bytes()).unwrap();
            let c3 = w.add_channel(s3, "/rs4/voxels", "cdr", &Default::default()).unwrap();
            w.write_to_known_channel(&h(c3, 6), &map).unwrap();
        }
        w.write_to_known_channel(&h(c2, 10), &js(10)).unwrap();
        w.write_to_known_channel(&h(c2, 20), &[0, 1, 0, 0, 0xff, 0xff, 0xff, 0x7f]).unwrap();
        w.finish().unwrap();
        p
    };
    let named = |e: &str, file: &str, topic: &str| {
        let schema = format!("topic {topic}: schema hrc_msgs/msg/VoxelGrid does not parse");
        assert!(e.contains(file) && e.contains(&schema), "{e}");
        assert!(e.contains("topic /joint_states: message at 20 ns does not decode"), "{e}");
    };
    let o = run(&["audit", bad_schema_log("badschema.mcap", "/rs4/voxels", false).to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    named(&stderr(&o), "badschema.mcap", "/rs4/voxels");
    assert!(stderr(&o).contains("no /rs4/voxels"), "{}", stderr(&o));

    // A bad schema on the recorded safety topic, beside good maps: the audit runs (exit 3).
    let o = run(&["audit", bad_schema_log("badsafety.mcap", "/rs4/safety", true).to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    named(&stderr(&o), "badsafety.mcap", "/rs4/safety");
    let v = json(&o);
    assert_eq!(v["joint_states"], 1);
    assert_eq!(v["frames"], 1);
    assert_eq!(v["lost_messages"], 1, "the joint state that does not decode");
    let kinds: Vec<(serde_json::Value, serde_json::Value)> =
        v["problems"].as_array().unwrap().iter().map(|p| (p["kind"].clone(), p["lost"].clone())).collect();
    assert_eq!(kinds, [("schema_mismatch".into(), 0.into()), ("undecodable_message".into(), 1.into())], "{v}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `hrc bench read` on the bundled session: its known counts (every one of its 10304 messages,
/// 80485888 payload bytes, decoded), rates that are those counts over the reported time, and
/// the median of the runs reported; a truncated copy reads fewer messages and counts its
/// problem.
#[test]
fn bench_read_of_the_demo_session_has_its_known_counts() {
    let o = run(&["bench", "read", "datasets/bags/demo.mcap", "--repeat", "3", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    let n = |k: &str| v[k].as_u64().unwrap_or_else(|| panic!("{k}: {v}"));
    assert_eq!([n("messages"), n("decoded"), n("bytes"), n("problems")], [10304, 10304, 80485888, 0], "{v}");
    let all: Vec<f64> = v["seconds_all"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert_eq!(all.len(), 3);
    assert!(all.windows(2).all(|w| w[0] <= w[1]) && all[0] > 0.0, "{all:?}");
    let seconds = v["seconds"].as_f64().unwrap();
    assert_eq!(seconds, all[1], "the median run");
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs();
    assert!(close(v["messages_per_s"].as_f64().unwrap(), 10304.0 / seconds), "{v}");
    assert!(close(v["mb_per_s"].as_f64().unwrap(), 80485888.0 / 1e6 / seconds), "{v}");
    assert_eq!(
        (v["rosbags"].clone(), v["speedup_vs_rosbags"].clone()),
        (serde_json::Value::Null, serde_json::Value::Null)
    );

    let dir = temp_dir("bench-read");
    let cut = dir.join("cut.mcap");
    let bytes = std::fs::read(workspace_root().join("datasets/bags/demo.mcap")).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let v = json(&run(&["bench", "read", cut.to_str().unwrap(), "--repeat", "1", "--json"]));
    assert_eq!(v["problems"], 1, "{v}");
    let read = v["messages"].as_u64().unwrap();
    assert!(read > 0 && read < 10304 && v["decoded"] == read, "{v}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The bundled session and its expected audit: a regression of the whole safety path.
#[test]
fn demo_session_audits_to_its_expected_figures() {
    let o = run(&["audit", "datasets/bags/demo.mcap", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let expected: serde_json::Value =
        serde_json::from_slice(&std::fs::read(workspace_root().join("datasets/bags/demo.audit.json")).unwrap())
            .unwrap();
    assert_eq!(json(&o), expected, "regenerate datasets/bags/demo.audit.json only for an intended change");
}

/// `hrc synth` is deterministic: it regenerates the bundled session byte for byte.
#[test]
fn demo_session_is_regenerated_byte_for_byte() {
    let dir = temp_dir("synth");
    let out = dir.join("demo.mcap");
    let o = run(&["synth", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(std::fs::read(&out).unwrap() == std::fs::read(workspace_root().join("datasets/bags/demo.mcap")).unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The replayable demo session's log is `hrc synth` output too, regenerated byte for byte by
/// the command its README gives.
#[test]
fn demo_replay_session_is_regenerated_byte_for_byte() {
    let dir = temp_dir("synth-session");
    let out = dir.join("session.mcap");
    let o =
        run(&["synth", out.to_str().unwrap(), "--duration-s", "60", "--joint-rate-hz", "50", "--human-near-m", "0.7"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let bundled = workspace_root().join("datasets/sessions/demo/session.mcap");
    assert!(std::fs::read(&out).unwrap() == std::fs::read(bundled).unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The `/rs4/points` form of the maps: cell centres with labels.
#[test]
fn audit_reads_maps_given_as_points() {
    let dir = temp_dir("points");
    let bag = dir.join("points.mcap");
    let mut w = BagWriter::create(&bag, WriteSettings::default()).unwrap();
    let fields: Vec<PointField> = ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(i, n)| PointField { name: n.to_string(), offset: 4 * i as u32, datatype: 7, count: 1 })
        .chain([PointField { name: "label".into(), offset: 12, datatype: 2, count: 1 }])
        .collect();
    let point = |x: f32, y: f32, z: f32, label: u8| {
        [x.to_le_bytes().as_slice(), &y.to_le_bytes(), &z.to_le_bytes(), &[label]].concat()
    };
    for k in 0..300u64 {
        let t = 1_000_000_000 + 2_000_000 * k;
        if k % 33 == 0 {
            // Robot cells around the base, a human 1.8 m away along x, on a 0.05 m lattice.
            let mut data = Vec::new();
            for z in 0..4 {
                data.extend(point(0.025, 0.025, 0.025 + 0.05 * z as f32, 2));
                data.extend(point(1.825, 0.025, 0.025 + 0.05 * z as f32, 1));
            }
            let n = (data.len() / 13) as u32;
            w.write(
                "/rs4/points",
                t,
                &PointCloud2 {
                    header: header(t, "cell"),
                    height: 1,
                    width: n,
                    fields: fields.clone(),
                    is_bigendian: false,
                    point_step: 13,
                    row_step: 13 * n,
                    data,
                    is_dense: true,
                },
            )
            .unwrap();
        }
        w.write(
            "/joint_states",
            t,
            &JointState {
                header: header(t, ""),
                name: UR_JOINTS.iter().map(|s| s.to_string()).collect(),
                position: vec![0.0; 6],
                velocity: vec![0.0; 6],
                effort: vec![],
            },
        )
        .unwrap();
    }
    w.finish().unwrap();
    let o = run(&["audit", bag.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["map_source"], "/rs4/points");
    assert_eq!(v["frames"], 10);
    assert!((v["min_distance_m"].as_f64().unwrap() - 1.8).abs() < 1e-6, "{v}");
    assert_eq!(v["violations"]["count"], 0);
    std::fs::remove_dir_all(&dir).unwrap();
}
