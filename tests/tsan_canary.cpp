// Not a unit test: .ci/run compiles this with -fsanitize=thread and expects ThreadSanitizer to
// report the deliberate race below. It proves that the TSan phase can fail, i.e. that the
// instrumented oneTBB it runs against makes TBB's task handoff visible without hiding races in
// parallel bodies (a suppression broad enough to silence the uninstrumented libtbb would).
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>

#include <chrono>
#include <cstdio>
#include <thread>
#include <vector>

int main() {
  std::vector<int> v(1 << 16, 1);
  long sum = 0;  // written by every chunk without synchronisation: a data race
  // 64 chunks of 1024 with a short sleep each: the main thread cannot finish them all before a
  // worker wakes and steals one, so two threads do write `sum` (with a pure arithmetic body the
  // main thread alone may run every chunk, and the race would go unseen).
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, v.size(), 1024),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      std::this_thread::sleep_for(std::chrono::milliseconds(2));
                      for (std::size_t i = r.begin(); i != r.end(); ++i) sum += v[i];
                    },
                    tbb::simple_partitioner());
  std::printf("sum %ld\n", sum);
  return 0;
}
