//! The firmware image for QEMU's `mps2-an386` (Cortex-M4F). Its encoders replay a sequence
//! of counts recorded from the simulator's run of `scenarios/paper-experiment.toml`
//! (`data/paper-experiment.counts`, embedded in the image), its PWM channels are registers
//! that only remember their duty; everything between is the loop of `src/lib.rs`. Output on
//! the semihosting console, one line per sample:
//!
//! ```text
//! u <k> <u1> <u2> <u3> <d1> <d2> <d3>
//! ```
//!
//! `u_i` the saturated command as the bits of an `f32` in hex (exact), `d_i` the signed duty
//! cycle written. Then `stack <bytes>` (high-water mark of the painted stack), `stack_loop <bytes>` (the same for the control loop alone),
//! `calib <ticks> <instructions>` and `updates <ticks> <n>` (SysTick ticks over a loop of known instruction
//! count and over `n` control updates: the host turns them into instructions per update
//! under `-icount shift=0`), and `end`. Run: `cargo run --release` in `firmware/`.
#![no_std]
#![no_main]

use core::convert::Infallible;
use cortex_m::peripheral::{syst::SystClkSource, SYST};
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use embedded_hal::digital::{self, OutputPin};
use embedded_hal::pwm::{self, SetDutyCycle};
use omnipbc_core::{EnergyShaping, Model, Reference, RobotParams, Vector3};
use omnipbc_firmware::{ControlLoop, EncoderOdometry, Encoders, HBridges};

/// The recorded counts: little-endian `i32` triples, one per 10 ms sample.
static COUNTS: &[u8] = include_bytes!("../data/paper-experiment.counts");

/// The robot of `scenarios/paper-experiment.toml`, as a firmware hard-codes it.
mod robot {
    /// s.
    pub const SAMPLE_TIME: f32 = 0.01;
    /// K_p = 20 I.
    pub const KP: [f32; 3] = [20.0, 20.0, 20.0];
    /// V: the command limit and the bridges' supply.
    pub const VOLTAGE_LIMIT: f32 = 24.0;
    /// PWM period register: 2000 duty steps.
    pub const PWM_LEVELS: u16 = 2000;
    /// 500 lines, quadrature (x4), through the 185.7:1 gear: counts per wheel turn.
    pub const COUNTS_PER_WHEEL_REVOLUTION: f32 = 500.0 * 4.0 * 185.7;
    /// The pose at the first sample (`[initial] pose`).
    pub const INITIAL_POSE: [f32; 3] = [0.8, 0.0, 0.0];
}

/// Encoders that replay the recording, one triple per reading (the last repeats).
struct Replay {
    next: usize,
}

impl Replay {
    fn len() -> usize {
        COUNTS.len() / 12
    }
}

impl Encoders for Replay {
    fn counts(&mut self) -> [i32; 3] {
        let k = self.next.min(Self::len().saturating_sub(1));
        self.next += 1;
        core::array::from_fn(|i| {
            let o = 12 * k + 4 * i;
            i32::from_le_bytes([COUNTS[o], COUNTS[o + 1], COUNTS[o + 2], COUNTS[o + 3]])
        })
    }
}

/// A PWM channel that only holds its duty (a timer's compare register on a board).
#[derive(Default)]
struct Pwm {
    duty: u16,
}

impl pwm::ErrorType for Pwm {
    type Error = Infallible;
}

impl SetDutyCycle for Pwm {
    fn max_duty_cycle(&self) -> u16 {
        robot::PWM_LEVELS
    }
    fn set_duty_cycle(&mut self, duty: u16) -> Result<(), Infallible> {
        self.duty = duty;
        Ok(())
    }
}

/// A direction pin that only holds its level.
#[derive(Default)]
struct Dir {
    high: bool,
}

impl digital::ErrorType for Dir {
    type Error = Infallible;
}

impl OutputPin for Dir {
    fn set_low(&mut self) -> Result<(), Infallible> {
        self.high = false;
        Ok(())
    }
    fn set_high(&mut self) -> Result<(), Infallible> {
        self.high = true;
        Ok(())
    }
}

type Loop = ControlLoop<Replay, Pwm, Dir>;

fn build() -> Loop {
    let model = match Model::new(RobotParams::<f32>::paper()) {
        Ok(m) => m,
        Err(_) => fail("the paper's robot parameters were rejected"),
    };
    let kp = Vector3::from(robot::KP);
    let sensor = EncoderOdometry::new(
        &model,
        Replay { next: 0 },
        robot::COUNTS_PER_WHEEL_REVOLUTION,
        robot::SAMPLE_TIME,
        Vector3::from(robot::INITIAL_POSE),
    );
    let actuator = HBridges::new(
        Default::default(),
        Default::default(),
        robot::VOLTAGE_LIMIT,
        robot::VOLTAGE_LIMIT,
    );
    ControlLoop::new(
        EnergyShaping::passivity(model, kp),
        Reference::paper(0.0),
        sensor,
        actuator,
        robot::SAMPLE_TIME,
    )
}

fn fail(msg: &str) -> ! {
    hprintln!("error {}", msg);
    debug::exit(debug::EXIT_FAILURE);
    halt()
}

fn signed_duty(pwm: &Pwm, dir: &Dir) -> i32 {
    if dir.high {
        i32::from(pwm.duty)
    } else {
        -i32::from(pwm.duty)
    }
}

const PAINT: u32 = 0xA5A5_5A5A;

extern "C" {
    /// cortex-m-rt: the first address after the static data (where a heap would start).
    static mut __sheap: u32;
    /// cortex-m-rt: the initial stack pointer (top of RAM).
    static _stack_start: u32;
}

/// Paints the free stack below the current frame (less a margin) and returns the painted
/// range `[lo, hi)`.
fn paint_stack() -> (usize, usize) {
    let lo = core::ptr::addr_of_mut!(__sheap) as usize;
    let sp = cortex_m::register::msp::read() as usize;
    let hi = (sp - 256) & !3;
    let mut p = lo;
    while p < hi {
        // SAFETY: [lo, hi) lies between the end of the static data and the live stack
        // (256 bytes below the stack pointer); nothing else uses it; no heap.
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
    (lo, hi)
}

/// The lowest address whose paint was overwritten, i.e. the deepest stack use.
fn stack_low_water(lo: usize, hi: usize) -> usize {
    let mut p = lo;
    // SAFETY: reads of the range painted above, word-aligned.
    while p < hi && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    p
}

/// A loop of exactly `2 n + 2` instructions (`subs`/`bne` per iteration, `mov` and the
/// final fall-through counted once each), to calibrate SysTick ticks against instructions.
#[inline(never)]
fn known_instructions(n: u32) {
    // SAFETY: touches only the named scratch register.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {0}, {0}, #1",
            "bne 2b",
            inout(reg) n => _,
            options(nomem, nostack),
        );
    }
}

fn systick_elapsed(start: u32) -> u32 {
    // SysTick counts down, 24 bits.
    start.wrapping_sub(SYST::get_current()) & 0x00FF_FFFF
}

#[entry]
fn main() -> ! {
    let stack_top = core::ptr::addr_of!(_stack_start) as usize;
    let (lo, hi) = paint_stack();
    let n = Replay::len();
    if n == 0 {
        fail("the recording is empty");
    }

    // The replay: every sample's saturated command and duty cycles.
    let mut l = build();
    for k in 0..n {
        let s = l.tick();
        let lim = l.actuator.limit();
        let u = s.command.u.map(|v| v.clamp(-lim, lim));
        let d = |i: usize| {
            let (p, dir) = l.actuator.channel(i);
            signed_duty(p, dir)
        };
        hprintln!(
            "u {} {:08x} {:08x} {:08x} {} {} {}",
            k,
            u.x.to_bits(),
            u.y.to_bits(),
            u.z.to_bits(),
            d(0),
            d(1),
            d(2)
        );
    }
    let low = stack_low_water(lo, hi);
    hprintln!("stack {}", stack_top - low);

    // Instructions per update: SysTick on the processor clock, free-running.
    let mut cp = match cortex_m::Peripherals::take() {
        Some(p) => p,
        None => fail("core peripherals taken twice"),
    };
    cp.SYST.set_clock_source(SystClkSource::Core);
    cp.SYST.set_reload(0x00FF_FFFF);
    cp.SYST.clear_current();
    cp.SYST.enable_counter();
    const CALIB: u32 = 1_000_000;
    let t0 = SYST::get_current();
    known_instructions(CALIB);
    let calib = systick_elapsed(t0);
    hprintln!("calib {} {}", calib, 2 * CALIB + 2);
    // The control loop alone (no printing): stack and time.
    let (lo, hi) = paint_stack();
    let mut l = build();
    let t0 = SYST::get_current();
    for _ in 0..n {
        core::hint::black_box(l.tick());
    }
    let ticks = systick_elapsed(t0);
    let low = stack_low_water(lo, hi);
    hprintln!("stack_loop {}", stack_top - low);
    hprintln!("updates {} {}", ticks, n);
    hprintln!("faults {}", l.actuator.faults);
    hprintln!("end");
    debug::exit(debug::EXIT_SUCCESS);
    halt()
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    hprintln!("error panic");
    debug::exit(debug::EXIT_FAILURE);
    halt()
}

/// Where the image stops if the debugger (QEMU) did not end it on `debug::exit`.
fn halt() -> ! {
    loop {
        cortex_m::asm::wfi();
    }
}
