// flatrate firmware replay — the shape of the recorded data (scripts/firmware-record writes it:
// data/<flight>.bin, one record per 1 ms tick, and data/<flight>.hpp, the rest as constants).
#pragma once

#include <cstdint>
#include <cstring>

namespace fwdata {

/// One pose as delivered to the autopilot: sampled at t_sample_us, arriving at tick arrival_tick
/// (whose time is (arrival_tick + 1) ms), position p_W [m] and attitude q_WB (w, x, y, z).
struct PoseRecord {
  std::int32_t t_sample_us;
  std::int32_t arrival_tick;
  float p[3];
  float q[4];
};

/// One rotor of a generated vehicle (flatrate::Rotor's fields, float).
struct RotorRecord {
  float p_B[3];
  float axis_B[3];
  int spin;
  float k_n, k_m, n_min, n_max, tau_up, tau_down;
};

// Scales of the tick records: what the sensor's integer counts mean.
constexpr float kGyroLsb = 1e-3f;        // rad/s per count
constexpr float kAccelLsb = 5e-3f;       // m/s^2 per count
constexpr float kSpeedLsb = 1.0f / 64;   // rad/s per count

/// The tick records of a flight: gyro int16[3], specific force int16[3], rotor speeds
/// uint16[rotors], little endian, packed.
struct TickRecords {
  const unsigned char* begin;
  const unsigned char* end;
  int rotors;

  int record_bytes() const { return 12 + 2 * rotors; }
  int count() const { return static_cast<int>(end - begin) / record_bytes(); }
  void read(int k, float w_B[3], float f_B[3], float* n) const {
    const unsigned char* r = begin + k * record_bytes();
    for (int i = 0; i < 3; ++i) {
      std::int16_t g, a;
      std::memcpy(&g, r + 2 * i, 2);
      std::memcpy(&a, r + 6 + 2 * i, 2);
      w_B[i] = static_cast<float>(g) * kGyroLsb;
      f_B[i] = static_cast<float>(a) * kAccelLsb;
    }
    for (int i = 0; i < rotors; ++i) {
      std::uint16_t s;
      std::memcpy(&s, r + 12 + 2 * i, 2);
      n[i] = static_cast<float>(s) * kSpeedLsb;
    }
  }
};

}  // namespace fwdata

// The tick records, embedded by data/blobs.S (.incbin of data/<flight>.bin).
extern "C" const unsigned char fw_blob_firefly[], fw_blob_firefly_end[];
extern "C" const unsigned char fw_blob_quad[], fw_blob_quad_end[];
