// rosbag2's sqlite3 storage (Debian's libsqlite3): a `topics` table (id, name, type,
// serialization_format, and from schema 2 the offered QoS profiles, from schema 4 the type
// description hash) and a `messages` table (id, topic_id, timestamp [ns], data: the CDR bytes),
// read in timestamp order through rosbag2's own timestamp index. Schema 3 and later add a
// `schema` table with the version; this reader knows 1 to 4.
#include <sqlite3.h>

#include <stdexcept>

#include "ros2_storage.hpp"

namespace gcslam::io::ros2 {
namespace fs = std::filesystem;

namespace {

constexpr int kNewestSchema = 4;
constexpr int kBusyTimeoutMs = 1000;

class SqliteStorage : public Storage {
 public:
  SqliteStorage(const fs::path& file, const std::string& shown, uint64_t max_bytes) : shown_(shown), max_(max_bytes) {
    try {
      open(file);
    } catch (...) {
      sqlite3_finalize(stmt_);
      sqlite3_close(db_);
      throw;
    }
  }
  ~SqliteStorage() override {
    sqlite3_finalize(stmt_);
    sqlite3_close(db_);
  }

  const std::vector<StorageTopic>& topics() const override { return topics_; }
  double progress() const override {
    return rows_ > 0 ? std::min(1.0, static_cast<double>(read_) / static_cast<double>(rows_)) : (done_ ? 1.0 : -1.0);
  }
  std::string describe() const override { return "sqlite3, schema version " + std::to_string(schema_); }

  std::optional<RawMessage> next(std::vector<InputDamage>* damage) override {
    while (!done_) {
      const int rc = sqlite3_step(stmt_);
      if (rc == SQLITE_DONE) break;
      if (rc != SQLITE_ROW) {
        done_ = true;
        damage->push_back({shown_, last_id_ < 0 ? "its first message row" : "the row after id " + std::to_string(last_id_),
                           why(rc) + "; every message before it was read"});
        break;
      }
      ++read_;
      last_id_ = sqlite3_column_int64(stmt_, 0);
      const int64_t bytes = sqlite3_column_bytes(stmt_, 3);
      if (static_cast<uint64_t>(bytes) > max_) {
        damage->push_back({shown_, "row " + std::to_string(last_id_),
                           "a message of " + std::to_string(bytes) + " bytes, above runtime.max_record_mb; stepped over"});
        continue;
      }
      RawMessage m;
      m.topic_id = static_cast<uint32_t>(sqlite3_column_int64(stmt_, 1));
      m.log_time_ns = sqlite3_column_int64(stmt_, 2);
      const void* blob = sqlite3_column_blob(stmt_, 3);
      m.data = blob ? std::string_view(static_cast<const char*>(blob), static_cast<size_t>(bytes)) : std::string_view();
      m.where = shown_ + ", row " + std::to_string(last_id_);
      return m;
    }
    done_ = true;
    return std::nullopt;
  }

 private:
  /// Opens the database and checks its tables and schema; throws what is wrong.
  void open(const fs::path& file) {
    if (sqlite3_open_v2(file.c_str(), &db_, SQLITE_OPEN_READONLY | SQLITE_OPEN_NOMUTEX, nullptr) != SQLITE_OK)
      fail("cannot open it");
    sqlite3_busy_timeout(db_, kBusyTimeoutMs);
    if (!hasTable("messages") || !hasTable("topics"))
      throw std::runtime_error(shown_ + ": an sqlite3 database without rosbag2's `topics` and `messages` tables");
    schema_ = readSchemaVersion();
    if (schema_ > kNewestSchema)
      throw std::runtime_error(shown_ + ": rosbag2 sqlite3 schema version " + std::to_string(schema_) +
                               ", newer than this reader knows (1 to " + std::to_string(kNewestSchema) + ")");
    readTopics();
    if (sqlite3_prepare_v2(db_, "SELECT id, topic_id, timestamp, data FROM messages ORDER BY timestamp, id", -1,
                           &stmt_, nullptr) != SQLITE_OK)
      fail("cannot read its messages table");
  }

  [[noreturn]] void fail(const std::string& what) const { throw std::runtime_error(shown_ + ": " + what + ": " + why(db_ ? sqlite3_errcode(db_) : SQLITE_ERROR)); }

  std::string why(int rc) const {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
    switch (rc & 0xff) {
      case SQLITE_BUSY: case SQLITE_LOCKED:
        return "locked by another process (a recorder still writing it?): sqlite3 says " + msg;
      case SQLITE_CORRUPT: return "the database is corrupt: sqlite3 says " + msg;
      case SQLITE_NOTADB: return "not an sqlite3 database: sqlite3 says " + msg;
      default: return "sqlite3 says " + msg + " (code " + std::to_string(rc) + ")";
    }
  }

  bool hasTable(const char* name) {
    sqlite3_stmt* s = nullptr;
    if (sqlite3_prepare_v2(db_, "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?", -1, &s, nullptr) != SQLITE_OK)
      fail("cannot read its list of tables");
    sqlite3_bind_text(s, 1, name, -1, SQLITE_STATIC);
    const int rc = sqlite3_step(s);
    sqlite3_finalize(s);
    if (rc != SQLITE_ROW && rc != SQLITE_DONE) fail("cannot read its list of tables");
    return rc == SQLITE_ROW;
  }

  /// The `schema` table's version (schema 3 on); before it, 2 if topics has the QoS column.
  int readSchemaVersion() {
    if (hasTable("schema")) {
      sqlite3_stmt* s = nullptr;
      int v = -1;
      if (sqlite3_prepare_v2(db_, "SELECT MAX(schema_version) FROM schema", -1, &s, nullptr) == SQLITE_OK &&
          sqlite3_step(s) == SQLITE_ROW)
        v = sqlite3_column_int(s, 0);
      sqlite3_finalize(s);
      if (v < 1) fail("its schema table holds no version");
      return v;
    }
    sqlite3_stmt* s = nullptr;
    const bool qos = sqlite3_prepare_v2(db_, "SELECT offered_qos_profiles FROM topics LIMIT 0", -1, &s, nullptr) == SQLITE_OK;
    sqlite3_finalize(s);
    return qos ? 2 : 1;
  }

  void readTopics() {
    sqlite3_stmt* s = nullptr;
    if (sqlite3_prepare_v2(db_, "SELECT id, name, type, serialization_format FROM topics ORDER BY id", -1, &s, nullptr) != SQLITE_OK)
      fail("cannot read its topics table");
    int rc;
    auto text = [&](int col) {
      const unsigned char* t = sqlite3_column_text(s, col);
      return t ? std::string(reinterpret_cast<const char*>(t)) : std::string();
    };
    while ((rc = sqlite3_step(s)) == SQLITE_ROW) {
      StorageTopic t;
      t.id = static_cast<uint32_t>(sqlite3_column_int64(s, 0));
      t.name = text(1), t.type = text(2), t.serialization = text(3);
      topics_.push_back(t);
    }
    sqlite3_finalize(s);
    if (rc != SQLITE_DONE) fail("cannot read its topics table");
    // Counts per topic (for --list and the progress); a damaged table leaves them unknown.
    if (sqlite3_prepare_v2(db_, "SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id", -1, &s, nullptr) != SQLITE_OK) return;
    std::vector<std::pair<uint32_t, int64_t>> counts;
    while ((rc = sqlite3_step(s)) == SQLITE_ROW)
      counts.emplace_back(static_cast<uint32_t>(sqlite3_column_int64(s, 0)), sqlite3_column_int64(s, 1));
    sqlite3_finalize(s);
    if (rc != SQLITE_DONE) return;
    for (auto& t : topics_) t.messages = 0;
    for (const auto& [id, n] : counts) {
      rows_ += n;
      for (auto& t : topics_)
        if (t.id == id) t.messages = n;
    }
  }

  std::string shown_;
  uint64_t max_;
  sqlite3* db_ = nullptr;
  sqlite3_stmt* stmt_ = nullptr;
  std::vector<StorageTopic> topics_;
  int schema_ = 0;
  int64_t rows_ = 0, read_ = 0, last_id_ = -1;
  bool done_ = false;
};

}  // namespace

std::unique_ptr<Storage> openSqlite(const fs::path& file, const std::string& shown, uint64_t max_bytes) {
  return std::make_unique<SqliteStorage>(file, shown, max_bytes);
}

}  // namespace gcslam::io::ros2
