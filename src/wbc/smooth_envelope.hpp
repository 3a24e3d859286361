// A profile's envelope over a window, smoothed: shared by ReachProfile and PlanClock.
#pragma once

#include <algorithm>
#include <cmath>

namespace stride::wbc {

// out[i]: in[] smoothed with a raised cosine of half width w; a point outside [0, n) reads
// `outside`, or with NaN the nearest end's value.
inline void smooth_raised_cosine(const double* in, double* out, int n, int w, double outside) {
  for (int i = 0; i < n; ++i) {
    double sum = 0.0, wsum = 0.0;
    for (int j = -w; j <= w; ++j) {
      const double k = 1.0 + std::cos(M_PI * j / (w + 1));
      const int at = i + j;
      const bool inside = at >= 0 && at < n;
      sum += k * (inside || std::isnan(outside) ? in[std::clamp(at, 0, n - 1)] : outside);
      wsum += k;
    }
    out[i] = sum / wsum;
  }
}

// out[i]: the largest (take_max) or smallest of in[j] for |j - i| <= w, smoothed with a raised
// cosine of half width w, so never below (above) in[i]. In the smoothing a point outside [0, n)
// reads `outside`, or with NaN the nearest end's value. scratch holds n values.
inline void smooth_envelope(const double* in, double* scratch, double* out, int n, int w,
                            bool take_max, double outside) {
  for (int i = 0; i < n; ++i) {
    double m = in[i];
    for (int j = std::max(0, i - w); j <= std::min(n - 1, i + w); ++j) {
      m = take_max ? std::max(m, in[j]) : std::min(m, in[j]);
    }
    scratch[i] = m;
  }
  smooth_raised_cosine(scratch, out, n, w, outside);
}

}  // namespace stride::wbc
