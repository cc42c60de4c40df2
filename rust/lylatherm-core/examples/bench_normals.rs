//! Normals per second of the two Wiener streams (prototype).
use lylatherm_core::randomness::{fill_standard_normals, lanes::LaneGenerator, noise_stream};
fn main() {
    {
        let mut a = LaneGenerator::new(&noise_stream(3));
        let mut b = a.clone();
        let (mut x, mut y) = (vec![0.0; 995], vec![0.0; 995]);
        let mut diff = 0;
        let mut c = a.clone();
        let mut z = vec![0.0; 995];
        let mut diff2 = 0;
        for _ in 0..1000 {
            a.fill_avx512(&mut x, 0.5);
            b.fill_portable(&mut y, 0.5);
            c.fill_avx2(&mut z, 0.5);
            diff += x.iter().zip(&y).filter(|(p, q)| p.to_bits() != q.to_bits()).count();
            diff2 += z.iter().zip(&y).filter(|(p, q)| p.to_bits() != q.to_bits()).count();
        }
        println!("differences avx512 vs portable: {diff}, avx2 {diff2}; equal state {} {}", a == b, c == b);
    }
    let mut buf = vec![0.0; 995];
    let reps: usize = std::env::var("REPS").map_or(50_000, |v| v.parse().unwrap());
    let (mut best_a, mut best_b, mut best_c) = (f64::MAX, f64::MAX, f64::MAX);
    for round in 0..10 {
        let mut g = noise_stream(1);
        let t = std::time::Instant::now();
        let mut acc = 0.0;
        for _ in 0..reps {
            fill_standard_normals(&mut g, &mut buf, 0.01);
            acc += buf[7];
        }
        let a = t.elapsed().as_secs_f64() / reps as f64 * 1e6;
        let mut l = LaneGenerator::new(&noise_stream(1));
        let t = std::time::Instant::now();
        for _ in 0..reps {
            l.fill_avx2(&mut buf, 0.01);
            acc += buf[7];
        }
        let b = t.elapsed().as_secs_f64() / reps as f64 * 1e6;
        let t = std::time::Instant::now();
        for _ in 0..reps {
            l.fill_avx512(&mut buf, 0.01);
            acc += buf[7];
        }
        let c = t.elapsed().as_secs_f64() / reps as f64 * 1e6;
        best_c = best_c.min(c);
        best_a = best_a.min(a);
        best_b = best_b.min(b);
        let _ = (round, acc);
    }
    println!("min of 10: sequential {best_a:.3} us / 995, avx2 {best_b:.3}, avx512 {best_c:.3} us / 995");
}
#[allow(dead_code)]
fn check() {}
