#pragma once
// `db sync`: a bench's own SQLite store pushed into the lab's PostgreSQL
// store (docs/schema.md, "The lab store").
//
// - Idempotent: runs and trials are matched by their UUIDs, every other row
//   by its parent and its local id, so a second sync adds nothing.
// - Resumable: a stream's chunks go in, in order, in transactions of
//   SyncOptions::chunks_per_commit; an interrupted sync (network, server,
//   kill) resumes after the last chunk the lab store committed.
// - Exact: chunks travel as they are stored (the same bytes, binary COPY).
// - Bounded memory: one COPY buffer and one chunk at a time, whatever the
//   trial's size.
// Only what the local store has committed is sent; a trial still recording
// sends its committed chunks, and the next sync the rest.

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "ratebench/core/result.h"

namespace ratebench::db {

// Lets another thread stop a sync that waits on the network: from abort()
// on, connecting fails at once and the sync's open connections are shut
// down (whatever libpq call waits on them returns an error).
class SyncAbort {
 public:
  void abort();
  bool aborted() const;
  // A connection's socket, while it is open.
  void attach(int fd);
  void detach(int fd);

 private:
  mutable std::mutex m_;
  bool aborted_ = false;
  std::set<int> fds_;
};

struct SyncOptions {
  int64_t after_run_id = 0;     // only the runs after this one (run --sync-to: this process's)
  int chunks_per_commit = 256;  // about 4 min of a 2 kHz stream per transaction
  SyncAbort* abort = nullptr;   // stops the sync from another thread
};

struct SyncResult {
  int64_t runs = 0, trials = 0;  // in the local store's scope (all, or the run)
  int64_t chunks_sent = 0, samples_sent = 0, measurements_sent = 0, events_sent = 0;
  std::vector<std::string> trials_synced;  // UUIDs of ended trials now wholly in the lab store
  std::vector<std::string> runs_refused;   // runs another login delivered, and why
};

// Pushes `local_path` (a SQLite store) into the lab store at `lab` (a
// postgresql:// URI or a libpq keyword string such as service=NAME).
Result<SyncResult> sync_to_lab(const std::string& local_path, const std::string& lab, const SyncOptions& options = {});

// Whether `lab` names a lab store libpq can parse (run --sync-to checks it
// before the run starts; the message never quotes it).
Status check_lab_location(const std::string& lab);

// `run --sync-to`: syncs the run's trials in a thread of its own, after each
// trial ends (the thread looks every period) and once more at the end. The
// recording never waits on it: a server that is down or unreachable only
// delays the sync (retried with a growing pause), and finish() says what is
// still unsynced, for the run's summary.
class BackgroundSync {
 public:
  static constexpr std::chrono::milliseconds kFinishGrace{2000};  // see finish()
  BackgroundSync(std::string local_path, std::string lab, int64_t after_run_id,
                 std::chrono::milliseconds period = std::chrono::milliseconds(2000),
                 std::chrono::milliseconds finish_grace = kFinishGrace);
  ~BackgroundSync();
  BackgroundSync(const BackgroundSync&) = delete;
  BackgroundSync& operator=(const BackgroundSync&) = delete;

  struct Outcome {
    bool complete = false;                // the last pass, after the run ended, delivered everything
    std::set<std::string> trials_synced;  // UUIDs
    std::string last_error;               // of the last failed pass, if any
  };
  // After the run: one last pass over the connection the run opened when it
  // started, waited for at most kFinishGrace. A lab store that has not
  // answered (down, hung, out of reach) is not waited for: a first
  // connection attempt gets kFinishGrace from its start (the run's start),
  // and after a failure the run's end tries no more. The pass is stopped; the
  // next db sync sends what is missing.
  Outcome finish();

 private:
  void loop();

  std::string local_, lab_;
  int64_t after_;
  std::chrono::milliseconds period_, grace_;
  std::mutex m_;
  std::condition_variable cv_;
  enum class State { connecting, connected, idle };  // idle: not connected, waiting to try again
  State state_ = State::connecting;
  std::chrono::steady_clock::time_point connecting_since_;
  int failures_ = 0;  // connections and passes that failed
  bool stop_ = false, finished_ = false;
  std::condition_variable done_;
  SyncAbort abort_;
  Outcome out_;
  std::thread thread_;
};

}  // namespace ratebench::db
