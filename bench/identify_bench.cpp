// Identification targets of issue 11 as a seeded benchmark (bench/README.md, "Identification").
// Not a timing: a plain program that flies N seeded `identify` flights on the Simbody plant with
// the paper's noise and a random model error (mass, inertia, k_n, k_m, tau each uniform in
// +-20 %), identifies k from a 30 % wrong initial guess (1.3 x the plant's truth) and reports:
//   - per k_w the time from the start of the manoeuvre after which the EKF stays within 5 %,
//     the fraction of runs within 5 % at 3 s; k_T (ML) within 2 % at 10 s;
//   - the batch fit's error and whether the truth is inside 3 sigma, also without the rotor drag
//     yaw moment (FitOptions::rotor_drag_moment off: the fit before issue 26 part 2);
//   - the linear drag d_x, d_y, d_z against the plant's c_d sum n / m (d_z: 0);
//   - for the first F seeds: `fast` flown with the identified k, with the true k, with the URDF's.
//
//   identify_bench [--urdf FILE] [--runs N] [--fast F] [--duration S] [--drag-window S]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <unistd.h>

#include "flatrate/identify.hpp"
#include "flatrate/plant/flight.hpp"
#include "flatrate/plant/model_error.hpp"
#include "flatrate/urdf.hpp"

namespace fp = flatrate::plant;

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double max_abs(const std::vector<double>& v) {
  double m = 0.0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

}  // namespace

int main(int argc, char** argv) {
  std::string urdf = std::string(FLATRATE_MODELS_DIR) + "/firefly.urdf";
  int runs = 100, fast = 10;
  double duration = 12.0;
  double drag_window = flatrate::DragFitOptions{}.window;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--urdf") urdf = argv[i + 1];
    else if (a == "--runs") runs = std::atoi(argv[i + 1]);
    else if (a == "--fast") fast = std::atoi(argv[i + 1]);
    else if (a == "--duration") duration = std::atof(argv[i + 1]);
    else if (a == "--drag-window") drag_window = std::atof(argv[i + 1]);
  }
  flatrate::RotorGeometryD g;
  if (!flatrate::load_urdf_geometry(urdf, &g).ok()) return 2;
  const char* names[4] = {"k_wx", "k_wy", "k_wz", "k_T"};
  std::vector<double> settle_time[3], err3[3], err_end[3], ml10, ml_end, batch_err[4], batch_z[4];
  int within3[3] = {0, 0, 0}, ml_within10 = 0, batch_within1[4] = {0, 0, 0, 0}, covered[4] = {0, 0, 0, 0};
  // the same logs fitted without the rotor drag yaw moment (the fit before issue 26 part 2)
  std::vector<double> plain_err[4], plain_z[4];
  int plain_within1[4] = {0, 0, 0, 0}, plain_covered[4] = {0, 0, 0, 0};
  std::vector<double> damping, bias;
  std::vector<double> drag_err[3], drag_z[3];  // d_x, d_y: relative error; d_z: d_z / d_xy truth
  int drag_covered[3] = {0, 0, 0}, drag_valid[3] = {0, 0, 0}, drag_within5[3] = {0, 0, 0};
  std::vector<double> rms_ident, rms_true, rms_urdf;
  int done = 0;
  for (int seed = 1; seed <= runs; ++seed) {
    fp::FlightConfig c;
    c.urdf_path = urdf;
    c.scenario = "identify";
    c.duration = duration;
    c.seed = static_cast<std::uint64_t>(seed);
    c.model_error = "random:0.2,com_x=0,com_y=0,com_z=0,tilt=0";  // scale errors: the truth k is exact
    c.sensor_log_path = "/tmp/flatrate_identify_bench_" + std::to_string(static_cast<long>(getpid())) + ".csv";
    fp::FlightMetrics m;
    if (!fp::fly(c, &m).ok() || m.crashed) {
      std::printf("seed %d: flight failed (%s)\n", seed, m.crash_reason.c_str());
      continue;
    }
    flatrate::SensorLog log;
    if (!flatrate::read_sensor_log(c.sensor_log_path, &log).ok()) return 3;
    fp::ModelError me;
    if (!fp::parse_model_error(c.model_error, c.seed, &me).ok()) return 3;
    // the plant's linear drag: a translation moves every hub at v, so d_x = d_y = c_d sum n_i / m
    double sum_n = 0.0;
    for (int j = 0; j < log.num_rotors; ++j) sum_n += log.rotor_speeds.col(j).mean();
    const double d_xy = c.rotor_drag * sum_n / ((1.0 + me.mass) * g.mass);
    const Eigen::Vector4d truth = log.truth_k;
    flatrate::IdentifyOptions o;
    o.k_initial = 1.3 * truth;  // 30 % wrong
    // The random model error puts the truth up to 1.8x the URDF's k, so this start lies up to
    // 2.3x from it: beyond IdentifyOptions::max_factor (2), which identify() refuses. The bench
    // measures convergence from 30 % off, so it widens the factor.
    o.max_factor = 3.0;
    o.drag_fit.window = drag_window;
    const flatrate::IdentifyResult r = flatrate::identify(log, g, o);
    if (!flatrate::usable(r.status)) {
      std::printf("seed %d: %s\n", seed, r.message.c_str());
      continue;
    }
    ++done;
    for (int a = 0; a < 3; ++a) {
      double last_out = 0.0, at3 = std::nan("");
      for (std::size_t i = 0; i < r.trace.t.size(); ++i) {
        const double e = r.trace.k[i](a) / truth(a) - 1.0;
        if (std::abs(e) > 0.05) last_out = r.trace.t[i];
        if (std::isnan(at3) && r.trace.t[i] >= 3.0) at3 = e;
      }
      settle_time[a].push_back(last_out);
      err3[a].push_back(at3);
      if (std::abs(at3) <= 0.05) ++within3[a];
      err_end[a].push_back(r.ekf[a].valid ? r.ekf[a].value / truth(a) - 1.0 : std::nan(""));
    }
    // k_T from the ML estimator after 10 s of samples
    for (std::size_t i = 0; i < r.trace.t.size(); ++i)
      if (r.trace.t[i] >= 10.0) {
        const double e = r.trace.k[i](3) / truth(3) - 1.0;
        ml10.push_back(e);
        if (std::abs(e) <= 0.02) ++ml_within10;
        break;
      }
    ml_end.push_back(r.ml.value / truth(3) - 1.0);
    for (int a = 0; a < 4; ++a) {
      if (r.batch_status != flatrate::Status::kOk) continue;
      const double e = r.batch[a].value - truth(a);
      batch_err[a].push_back(e / truth(a));
      batch_z[a].push_back(e / r.batch[a].sigma);
      if (std::abs(e / truth(a)) <= 0.01) ++batch_within1[a];
      if (std::abs(e) <= 3.0 * r.batch[a].sigma) ++covered[a];
    }
    if (r.batch_yaw_damping.valid) damping.push_back(r.batch_yaw_damping.value);
    if (r.batch_accel_bias.valid) bias.push_back(r.batch_accel_bias.value);
    for (int a = 0; a < 3; ++a) {
      if (!r.drag[a].valid) continue;
      ++drag_valid[a];
      const double truth_d = a < 2 ? d_xy : 0.0;
      drag_err[a].push_back((r.drag[a].value - truth_d) / d_xy);
      drag_z[a].push_back((r.drag[a].value - truth_d) / r.drag[a].sigma);
      if (std::abs(r.drag[a].value - truth_d) <= 3.0 * r.drag[a].sigma) ++drag_covered[a];
      if (std::abs(r.drag[a].value - truth_d) <= 0.05 * d_xy) ++drag_within5[a];
    }
    {
      flatrate::IdentifyOptions po = o;
      po.batch_rotor_drag_moment = false;
      po.drag = false;
      po.trace_interval = 0.0;
      const flatrate::IdentifyResult p = flatrate::identify(log, g, po);
      if (p.batch_status == flatrate::Status::kOk)
        for (int a = 0; a < 4; ++a) {
          const double e = p.batch[a].value - truth(a);
          plain_err[a].push_back(e / truth(a));
          plain_z[a].push_back(e / p.batch[a].sigma);
          if (std::abs(e / truth(a)) <= 0.01) ++plain_within1[a];
          if (std::abs(e) <= 3.0 * p.batch[a].sigma) ++plain_covered[a];
        }
    }
    // one line per seed: batch relative errors and |error| / sigma, with and without the nuisance parameters
    std::printf("seed %d:", seed);
    for (int a = 0; a < 4; ++a)
      if (!batch_err[a].empty() && !plain_err[a].empty())
        std::printf(" %s %+.3f%% z %.2f (no drag moment %+.3f%% z %.2f)", names[a], 100 * batch_err[a].back(), batch_z[a].back(),
                    100 * plain_err[a].back(), plain_z[a].back());
    std::printf(" d_z %.4f b_z %+.2e m/J_zz %.2f drag %.4f %.4f %+.4f (plant %.4f)\n", r.batch_yaw_damping.value,
                r.batch_accel_bias.value, r.batch_drag_moment.value, r.drag[0].value, r.drag[1].value, r.drag[2].value,
                d_xy);
    if (seed <= fast) {
      fp::FlightConfig f;
      f.urdf_path = urdf;
      f.scenario = "fast";
      f.seed = c.seed;
      f.model_error = c.model_error;
      fp::FlightMetrics mi, mt, mu;
      f.lumped_k = Eigen::Vector4d(r.batch[0].value, r.batch[1].value, r.batch[2].value, r.batch[3].value);
      const bool ok_i = fp::fly(f, &mi).ok();
      f.lumped_k = truth;
      const bool ok_t = fp::fly(f, &mt).ok();
      f.lumped_k.setZero();
      const bool ok_u = fp::fly(f, &mu).ok();
      if (ok_i && ok_t && ok_u) {
        rms_ident.push_back(mi.crashed ? std::nan("") : mi.rms_position_error);
        rms_true.push_back(mt.crashed ? std::nan("") : mt.rms_position_error);
        rms_urdf.push_back(mu.crashed ? std::nan("") : mu.rms_position_error);
      }
    }
    std::fflush(stdout);
  }
  if (done == 0) return 4;
  std::printf("urdf %s, %d runs identified of %d, manoeuvre %g s, model error random:0.2 (scale errors), "
              "initial guess 1.3 x truth\n\n", urdf.c_str(), done, runs, duration);
  std::printf("| parameter | EKF within 5 %% at 3 s | EKF stays within 5 %% after [s], median / max | EKF error at %g s, median / max |abs| |\n|---|---:|---:|---:|\n", duration);
  for (int a = 0; a < 3; ++a)
    std::printf("| %s | %d / %d | %.2f / %.2f | %+.3f %% / %.3f %% |\n", names[a], within3[a], done,
                median(settle_time[a]), *std::max_element(settle_time[a].begin(), settle_time[a].end()),
                100 * median(err_end[a]), 100 * max_abs(err_end[a]));
  std::printf("\nk_T (ML): within 2 %% at 10 s in %d / %zu runs; error at 10 s median %+.4f %%, max |.| %.4f %%; "
              "at the end median %+.4f %%\n\n", ml_within10, ml10.size(), 100 * median(ml10), 100 * max_abs(ml10),
              100 * median(ml_end));
  std::printf("| batch | within 1 %% | truth inside 3 sigma | error median / max |abs| | |error| / sigma median |\n|---|---:|---:|---:|---:|\n");
  for (int a = 0; a < 4; ++a) {
    std::vector<double> za;
    for (double z : batch_z[a]) za.push_back(std::abs(z));
    std::printf("| %s | %d / %zu | %d / %zu | %+.3f %% / %.3f %% | %.2f |\n", names[a], batch_within1[a], batch_err[a].size(),
                covered[a], batch_err[a].size(), 100 * median(batch_err[a]), 100 * max_abs(batch_err[a]), median(za));
  }
  std::printf("\nnuisance parameters: yaw damping d_z median %.4f 1/s (range %.4f .. %.4f), accelerometer bias b_z "
              "median %+.2e m/s^2 (max |.| %.2e)\n", median(damping),
              damping.empty() ? 0.0 : *std::min_element(damping.begin(), damping.end()),
              damping.empty() ? 0.0 : *std::max_element(damping.begin(), damping.end()), median(bias), max_abs(bias));
  std::printf("\n| drag (plant: d_x = d_y = c_d sum n / m, d_z = 0) | identified | within 5 %% of d_xy | truth inside 3 sigma | error / d_xy median / max |abs| | |error| / sigma median |\n|---|---:|---:|---:|---:|---:|\n");
  for (int a = 0; a < 3; ++a) {
    std::vector<double> za;
    for (double z : drag_z[a]) za.push_back(std::abs(z));
    std::printf("| d_%c | %d / %d | %d / %d | %d / %d | %+.3f %% / %.3f %% | %.2f |\n", "xyz"[a], drag_valid[a], done,
                drag_within5[a], drag_valid[a], drag_covered[a], drag_valid[a], 100 * median(drag_err[a]),
                100 * max_abs(drag_err[a]), median(za));
  }
  std::printf("\n| batch without the rotor drag yaw moment (before) | within 1 %% | truth inside 3 sigma | error median / max |abs| | |error| / sigma median |\n|---|---:|---:|---:|---:|\n");
  for (int a = 0; a < 4; ++a) {
    std::vector<double> za;
    for (double z : plain_z[a]) za.push_back(std::abs(z));
    std::printf("| %s | %d / %zu | %d / %zu | %+.3f %% / %.3f %% | %.2f |\n", names[a], plain_within1[a], plain_err[a].size(),
                plain_covered[a], plain_err[a].size(), 100 * median(plain_err[a]), 100 * max_abs(plain_err[a]), median(za));
  }
  std::fflush(stdout);
  if (!rms_true.empty()) {
    std::printf("\n`fast` with model error, %zu seeds, RMS position error [cm]:\n\n| seed | identified k | true k | URDF k | identified / true |\n|---:|---:|---:|---:|---:|\n", rms_true.size());
    std::vector<double> ratio;
    for (std::size_t i = 0; i < rms_true.size(); ++i) {
      ratio.push_back(rms_ident[i] / rms_true[i]);
      std::printf("| %zu | %.2f | %.2f | %.2f | %.3f |\n", i + 1, 100 * rms_ident[i], 100 * rms_true[i], 100 * rms_urdf[i],
                  ratio.back());
    }
    std::printf("\nmedian ratio identified / true %.3f, max %.3f\n", median(ratio), *std::max_element(ratio.begin(), ratio.end()));
  }
  return 0;
}
