// The wire codec per packet: encode + sign + verify + decode (BM_EncodeAuthDecode), for
// both messages, against the named peer of the same work done with libsodium's one-shot
// crypto_auth / crypto_auth_verify (which re-derives the HMAC's key blocks every call),
// plus the codec alone (no tag), the text codec, and the per-call tail.

#include <benchmark/benchmark.h>

#include <sodium.h>
#include "tail_timer.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <vector>

#include "rtms/net/auth.hpp"
#include "rtms/net/text_codec.hpp"
#include "rtms/net/wire.hpp"

namespace {

using namespace rtms::net;

Key bench_key() {
  std::array<std::uint8_t, kKeyBytes> k{};
  for (std::size_t i = 0; i < k.size(); ++i) k[i] = static_cast<std::uint8_t>(i * 7 + 1);
  return Key(k);
}

MasterSample message(MasterSample, std::uint64_t i) {
  MasterSample m;
  for (std::size_t j = 0; j < kMasterJoints; ++j) {
    m.joint_rad[j] = 0.001 * static_cast<double>((i + j) % 1000);
  }
  m.state = PeerState::kRunning;
  return m;
}

SlaveFeedback message(SlaveFeedback, std::uint64_t i) {
  SlaveFeedback f;
  f.force_n = {0.001 * static_cast<double>(i % 1000), -0.5, 0.25};
  f.has_master_torque = true;
  f.master_torque_nm = {0.1, 0.2, 0.3};
  f.echo = {7, i, 1000, 2000};
  f.state = PeerState::kRunning;
  return f;
}

template <typename T>
void BM_EncodeAuthDecode(benchmark::State& state) {
  const Authenticator auth(bench_key());
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  PacketMeta meta;
  T out;
  std::uint64_t i = 0;
  for (auto _ : state) {
    ++i;
    const std::size_t n = encode({7, i, 1000}, message(T{}, i), &auth, buf);
    const RejectReason r = decode({buf.data(), n}, &auth, meta, out);
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(out);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK_TEMPLATE(BM_EncodeAuthDecode, MasterSample);
BENCHMARK_TEMPLATE(BM_EncodeAuthDecode, SlaveFeedback);

// The peer: the same packets, tagged and checked with one-shot crypto_auth calls.
template <typename T>
void BM_EncodeAuthDecodeCryptoAuth(benchmark::State& state) {
  rtms::net::ensure_sodium();
  const Key key = bench_key();
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  PacketMeta meta;
  T out;
  std::uint64_t i = 0;
  constexpr std::size_t n = kPacketBytes<T>;
  for (auto _ : state) {
    ++i;
    encode({7, i, 1000}, message(T{}, i), nullptr, buf);
    crypto_auth(buf.data() + n - kTagBytes, buf.data(), n - kTagBytes, key.bytes().data());
    const bool ok = crypto_auth_verify(buf.data() + n - kTagBytes, buf.data(), n - kTagBytes,
                                       key.bytes().data()) == 0;
    const RejectReason r = decode({buf.data(), n}, nullptr, meta, out);
    benchmark::DoNotOptimize(ok);
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(out);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK_TEMPLATE(BM_EncodeAuthDecodeCryptoAuth, MasterSample);
BENCHMARK_TEMPLATE(BM_EncodeAuthDecodeCryptoAuth, SlaveFeedback);

// The codec without the tag (auth: none): what the MAC costs is the difference.
template <typename T>
void BM_EncodeDecodeNoAuth(benchmark::State& state) {
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  PacketMeta meta;
  T out;
  std::uint64_t i = 0;
  for (auto _ : state) {
    ++i;
    const std::size_t n = encode({7, i, 1000}, message(T{}, i), nullptr, buf);
    const RejectReason r = decode({buf.data(), n}, nullptr, meta, out);
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK_TEMPLATE(BM_EncodeDecodeNoAuth, MasterSample);
BENCHMARK_TEMPLATE(BM_EncodeDecodeNoAuth, SlaveFeedback);

void BM_TextEncodeDecode(benchmark::State& state) {
  const TextCodecConfig config{',', AngleUnit::kDeg};
  std::array<char, kMaxTextBytes> buf{};
  MasterSample out;
  std::uint64_t i = 0;
  for (auto _ : state) {
    const std::size_t n = encode_text(config, message(MasterSample{}, ++i), buf);
    const RejectReason r =
        decode_text(config, {reinterpret_cast<const std::uint8_t*>(buf.data()), n}, out);
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_TextEncodeDecode);

// Every call timed (the clock pair's own cost subtracted): p50, p99, p99.9, max.
void BM_EncodeAuthDecodeTail(benchmark::State& state) {
  using clock = rtms::bench::TailTimer::clock;
  rtms::bench::TailTimer timer;
  const Authenticator auth(bench_key());
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  PacketMeta meta;
  MasterSample out;
  std::uint64_t i = 0;
  for (auto _ : state) {
    ++i;
    const MasterSample m = message(MasterSample{}, i);
    const auto a = clock::now();
    const std::size_t n = encode({7, i, 1000}, m, &auth, buf);
    const RejectReason r = decode({buf.data(), n}, &auth, meta, out);
    benchmark::DoNotOptimize(r);
    const auto b = clock::now();
    timer.record(a, b);
  }
  timer.report(state);
}
BENCHMARK(BM_EncodeAuthDecodeTail);

}  // namespace
