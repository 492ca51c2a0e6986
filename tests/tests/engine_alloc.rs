//! The replay engine's ticks allocate only when something happens: a map arrives (decoded,
//! measured, handed to Alg. 2) or an event is recorded. The heap allocations of each tick are
//! counted by a global allocator in this test binary (its only test, so no other thread
//! allocates meanwhile).

// A counting allocator needs the unsafe calls that forward to the system allocator.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use hrc_core::replay::{AfterLog, Engine, LoadedSession, NullRecorder, ReplayConfig, SessionFiles, Tick};
use hrc_tests::workspace_root;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_tick_allocates_only_when_a_map_or_an_event_comes() {
    let dir = workspace_root().join("datasets/sessions/demo");
    let session = LoadedSession::load(SessionFiles::resolve(&dir, None, None, None).unwrap(), &[]).unwrap();
    let config = ReplayConfig { timeline_every: 1_000_000, profile_layers: false, ..ReplayConfig::default() };
    let ((out, per_tick), _) = session
        .with_world(AfterLog::Stop, |world, inputs| {
            let mut engine = Engine::new(&*world, inputs, &config).unwrap();
            let mut per_tick = Vec::new();
            loop {
                let before = ALLOCATIONS.load(Ordering::Relaxed);
                let t = engine.tick(world, &mut NullRecorder).unwrap();
                per_tick.push(ALLOCATIONS.load(Ordering::Relaxed) - before);
                if t == Tick::Done {
                    break;
                }
            }
            (engine.finish(&*world, &mut NullRecorder).unwrap(), per_tick)
        })
        .unwrap();
    let ticks = per_tick.len();
    let allocating = per_tick.iter().filter(|n| **n > 0).count() as u64;
    let (maps, events) = (out.summary.session.maps, out.events.len() as u64);
    eprintln!("{ticks} ticks, {allocating} of them allocating; {maps} maps, {events} events");
    assert!(ticks > 10_000 && maps > 100, "{ticks} ticks, {maps} maps");
    assert!(allocating <= maps + events, "{allocating} ticks allocated, with {maps} maps and {events} events");
}
