// The C++ Pinocchio anchor of `mbkin bench` (built and run by mbkin/bench/cpp.py).
//
// Per sample, in a plain C++ loop over T samples read from a file, with the outputs stored:
//   v+a route:  forwardKinematics(q, v, a), then getVelocity and getClassicalAcceleration of
//               every joint (LOCAL_WORLD_ALIGNED), 2 x 6 doubles per joint and sample;
//   jerk route: computeForwardKinematicsDerivatives(q, v, a), then per joint
//               getJointAccelerationDerivatives (LOCAL_WORLD_ALIGNED) and
//               a_dq v + a_dv a + a_da jerk (6 doubles per joint and sample).
// Timing: std::chrono::steady_clock, one warm-up pass, then the best of REPEAT passes (a pass
// over few samples is repeated until it lasts about 2 ms and averaged).
//
// usage: anchor MODEL.txt SAMPLES.bin T REPEAT [DUMP.bin K]
//   MODEL.txt    pinocchio::Model::saveToText of the model (so that no Eigen object crosses
//                into the wheel's libraries: a -march=native build may align differently)
//   SAMPLES.bin  float64, native byte order: q (T x nq), then v, a, jerk (T x nv each), rows
//   DUMP.bin     optional: the outputs of the first K samples, float64: velocity, acceleration
//                (v+a route) then jerk route, each (K x njoints-1 x 6) [linear, angular]
// stdout: one JSON line with ns per body-sample of both routes.

#include "pinocchio/algorithm/kinematics-derivatives.hpp"
#include "pinocchio/algorithm/kinematics.hpp"
#include "pinocchio/multibody.hpp"
#include "pinocchio/serialization.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <limits>
#include <string>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;
using Eigen::Map;
using Eigen::VectorXd;
typedef Eigen::Matrix<double, 6, 1> Vector6d;
typedef Eigen::Matrix<double, 6, Eigen::Dynamic> Matrix6xd;

struct Inputs
{
  long T, nq, nv;
  std::vector<double> q, v, a, j;  // row-major (T, nq) / (T, nv)
};

bool read_inputs(const char * path, Inputs & in)
{
  std::ifstream f(path, std::ios::binary);
  if (!f)
    return false;
  in.q.resize(in.T * in.nq);
  in.v.resize(in.T * in.nv);
  in.a.resize(in.T * in.nv);
  in.j.resize(in.T * in.nv);
  for (std::vector<double> * x : {&in.q, &in.v, &in.a, &in.j})
    f.read(reinterpret_cast<char *>(x->data()), std::streamsize(x->size() * sizeof(double)));
  return bool(f);
}

// v+a route over samples [0, n): out_v, out_a (n, nb, 6)
void route_va(
  const pinocchio::Model & model, pinocchio::Data & data, const Inputs & in, long n,
  double * out_v, double * out_a)
{
  const pinocchio::ReferenceFrame rf = pinocchio::LOCAL_WORLD_ALIGNED;
  const long nb = model.njoints - 1;
  for (long i = 0; i < n; ++i)
  {
    pinocchio::forwardKinematics(
      model, data, Map<const VectorXd>(&in.q[i * in.nq], in.nq),
      Map<const VectorXd>(&in.v[i * in.nv], in.nv), Map<const VectorXd>(&in.a[i * in.nv], in.nv));
    for (long b = 0; b < nb; ++b)
    {
      const pinocchio::JointIndex jid = pinocchio::JointIndex(b + 1);
      Map<Vector6d>(out_v + 6 * (i * nb + b)) = pinocchio::getVelocity(model, data, jid, rf).toVector();
      Map<Vector6d>(out_a + 6 * (i * nb + b)) =
        pinocchio::getClassicalAcceleration(model, data, jid, rf).toVector();
    }
  }
}

// jerk route over samples [0, n): out_j (n, nb, 6) = a_dq v + a_dv a + a_da jerk per joint
void route_jerk(
  const pinocchio::Model & model, pinocchio::Data & data, const Inputs & in, long n,
  double * out_j, Matrix6xd & v_dq, Matrix6xd & a_dq, Matrix6xd & a_dv, Matrix6xd & a_da)
{
  const pinocchio::ReferenceFrame rf = pinocchio::LOCAL_WORLD_ALIGNED;
  const long nb = model.njoints - 1;
  for (long i = 0; i < n; ++i)
  {
    Map<const VectorXd> q(&in.q[i * in.nq], in.nq), v(&in.v[i * in.nv], in.nv),
      a(&in.a[i * in.nv], in.nv), jerk(&in.j[i * in.nv], in.nv);
    pinocchio::computeForwardKinematicsDerivatives(model, data, q, v, a);
    for (long b = 0; b < nb; ++b)
    {
      // the getter fills the columns of the joint's support only: start from zero
      v_dq.setZero();
      a_dq.setZero();
      a_dv.setZero();
      a_da.setZero();
      pinocchio::getJointAccelerationDerivatives(
        model, data, pinocchio::JointIndex(b + 1), rf, v_dq, a_dq, a_dv, a_da);
      Map<Vector6d>(out_j + 6 * (i * nb + b)) = a_dq * v + a_dv * a + a_da * jerk;
    }
  }
}

// best time of one call of fn over all T samples, in [s]
template<typename F>
double best_seconds(F fn, int repeat)
{
  Clock::time_point t0 = Clock::now();
  fn();  // warm-up
  const double first = std::chrono::duration<double>(Clock::now() - t0).count();
  const long number = first > 0 ? std::max(1L, long(2e-3 / first)) : 1L;
  double best = std::numeric_limits<double>::infinity();
  for (int r = 0; r < std::max(1, repeat); ++r)
  {
    t0 = Clock::now();
    for (long k = 0; k < number; ++k)
      fn();
    best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count() / double(number));
  }
  return best;
}

bool write_dump(const char * path, const std::vector<double> & v, const std::vector<double> & a,
                const std::vector<double> & j, size_t count)
{
  std::ofstream f(path, std::ios::binary);
  for (const std::vector<double> * x : {&v, &a, &j})
    f.write(reinterpret_cast<const char *>(x->data()), std::streamsize(count * sizeof(double)));
  return bool(f);
}

} // namespace

int main(int argc, char ** argv)
{
  if (argc != 5 && argc != 7)
  {
    std::cerr << "usage: anchor MODEL.txt SAMPLES.bin T REPEAT [DUMP.bin K]" << std::endl;
    return 2;
  }
  pinocchio::Model model;
  try
  {
    model.loadFromText(argv[1]);
  }
  catch (const std::exception & e)
  {
    std::cerr << "anchor: cannot load the model " << argv[1] << ": " << e.what() << std::endl;
    return 1;
  }
  pinocchio::Data data(model);
  Inputs in;
  in.T = std::atol(argv[3]);
  in.nq = model.nq;
  in.nv = model.nv;
  const int repeat = std::atoi(argv[4]);
  if (in.T < 1 || !read_inputs(argv[2], in))
  {
    std::cerr << "anchor: cannot read " << in.T << " samples from " << argv[2] << std::endl;
    return 1;
  }
  const long nb = model.njoints - 1;
  std::vector<double> out_v(size_t(in.T * nb * 6)), out_a(out_v.size()), out_j(out_v.size());
  Matrix6xd v_dq = Matrix6xd::Zero(6, model.nv), a_dq = v_dq, a_dv = v_dq, a_da = v_dq;

  const double t_va = best_seconds(
    [&]() { route_va(model, data, in, in.T, out_v.data(), out_a.data()); }, repeat);
  const double t_jerk = best_seconds(
    [&]() { route_jerk(model, data, in, in.T, out_j.data(), v_dq, a_dq, a_dv, a_da); }, repeat);

  if (argc == 7)
  {
    const long k = std::min(in.T, std::atol(argv[6]));
    if (!write_dump(argv[5], out_v, out_a, out_j, size_t(k * nb * 6)))
    {
      std::cerr << "anchor: cannot write " << argv[5] << std::endl;
      return 1;
    }
  }
  const double per = 1e9 / double(in.T * nb);
  std::printf(
    "{\"nq\": %ld, \"nv\": %ld, \"nb\": %ld, \"samples\": %ld, \"va_seconds\": %.9e, "
    "\"jerk_seconds\": %.9e, \"va_ns\": %.6f, \"jerk_ns\": %.6f}\n",
    in.nq, in.nv, nb, in.T, t_va, t_jerk, t_va * per, t_jerk * per);
  return 0;
}
