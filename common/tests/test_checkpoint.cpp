#include <gtest/gtest.h>

#include <filesystem>

#include "gcslam/common/checkpoint.hpp"
#include "gcslam/common/checkpoint_writer.hpp"
#include "gcslam/common/fs.hpp"

using namespace gcslam;
using namespace gcslam::checkpoint;
namespace fs = std::filesystem;

namespace {

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("gcslam_checkpoint_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

Identity identity() { return {"odometry", "0123456789abcdef0123456789abcdef", 42}; }

std::string refusal(const std::function<void()>& f) {
  try {
    f();
  } catch (const Refused& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Checkpoint, SessionIdsAreRandomHex) {
  const std::string a = newSessionId(), b = newSessionId();
  EXPECT_TRUE(isSessionId(a));
  EXPECT_NE(a, b);
  EXPECT_FALSE(isSessionId("0123"));
  EXPECT_FALSE(isSessionId("0123456789ABCDEF0123456789abcdef"));
}

TEST(Checkpoint, SnapshotRoundTrip) {
  const fs::path f = freshDir("snap") / "odometry.snap";
  writeSnapshot(f, identity(), 1, "the state");
  const Snapshot s = readSnapshot(f, identity(), 1);
  EXPECT_EQ(s.version, 1u);
  EXPECT_EQ(s.payload, "the state");
}

TEST(Checkpoint, ASnapshotOfAnotherModuleSessionConfigOrVersionIsRefusedNamingTheByte) {
  const fs::path f = freshDir("refuse") / "odometry.snap";
  writeSnapshot(f, identity(), 2, "the state");
  Identity other = identity();
  other.module = "graph";
  EXPECT_NE(refusal([&] { readSnapshot(f, other, 2); }).find("byte 14: written by module 'odometry', not 'graph'"),
            std::string::npos);
  other = identity();
  other.session = "ffffffffffffffffffffffffffffffff";
  const std::string s = refusal([&] { readSnapshot(f, other, 2); });
  EXPECT_NE(s.find(f.string() + ": byte 22: of session 0123456789abcdef0123456789abcdef, not of this session ffff"),
            std::string::npos) << s;
  other = identity();
  other.config_hash = 7;
  EXPECT_NE(refusal([&] { readSnapshot(f, other, 2); }).find("written with another odometry config"), std::string::npos);
  EXPECT_NE(refusal([&] { readSnapshot(f, identity(), 1); }).find("odometry state version 2 (this build reads 1 to 1)"),
            std::string::npos);
  // A newer file format.
  std::string bytes = readFile(f);
  bytes[8] = 9;
  EXPECT_NE(refusal([&] { decodeSnapshot(bytes, "x", identity(), 2); }).find("x: byte 8: format 9"), std::string::npos);
  EXPECT_NE(refusal([&] { readSnapshot(f.parent_path() / "missing.snap", identity(), 2); }).find("missing.snap"),
            std::string::npos);
}

TEST(Checkpoint, EveryTruncationAndEveryBitFlipOfASnapshotIsRefused) {
  const std::string bytes = encodeSnapshot(identity(), 1, std::string(100, 'x'));
  for (size_t n = 0; n < bytes.size(); ++n)
    EXPECT_FALSE(refusal([&] { decodeSnapshot(bytes.substr(0, n), "cut", identity(), 1); }).empty()) << n;
  for (size_t i = 0; i < bytes.size(); ++i)
    for (int bit = 0; bit < 8; bit += 3) {
      std::string b = bytes;
      b[i] = static_cast<char>(b[i] ^ (1 << bit));
      const std::string why = refusal([&] { decodeSnapshot(b, "flipped", identity(), 1); });
      EXPECT_NE(why.find("flipped: byte"), std::string::npos) << "byte " << i << " bit " << bit << ": " << why;
    }
}

TEST(Checkpoint, AJournalKeepsItsWholeRecordsAndDropsATornLastOne) {
  const fs::path f = freshDir("journal") / "graph.journal";
  Identity id = identity();
  id.module = "graph";
  {
    JournalWriter w(f, id);
    for (int i = 0; i < 5; ++i) w.append(static_cast<uint8_t>(i), std::string(10 + i, static_cast<char>('a' + i)));
    w.flush();
    EXPECT_EQ(w.bufferedBytes(), 0u);
    EXPECT_EQ(w.durableBytes(), fs::file_size(f));
  }
  const JournalContents c = readJournal(f, id);
  ASSERT_EQ(c.records.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(c.records[i].type, i);
    EXPECT_EQ(c.records[i].payload, std::string(10 + i, static_cast<char>('a' + i)));
  }
  EXPECT_EQ(c.torn_bytes, 0u);
  // Cut anywhere after the header: the whole records before the cut, the rest reported torn.
  const std::string bytes = readFile(f);
  const uint64_t header = c.records[0].offset;
  for (size_t n = header; n <= bytes.size(); ++n) {
    const JournalContents p = decodeJournal(bytes.substr(0, n), "cut", id);
    size_t whole = 0;
    while (whole < c.records.size() && (whole + 1 == c.records.size() ? bytes.size() : c.records[whole + 1].offset) <= n)
      ++whole;
    EXPECT_EQ(p.records.size(), whole) << n;
    EXPECT_EQ(p.good_bytes + p.torn_bytes, n);
  }
  // Continued after a tear: the torn bytes are cut off, new records follow the whole ones.
  const JournalContents torn = decodeJournal(bytes.substr(0, bytes.size() - 3), "cut", id);
  writeFileAtomic(f, bytes.substr(0, bytes.size() - 3));
  {
    JournalWriter w(f, torn.good_bytes);
    w.append(9, "after the crash");
    w.flush();
  }
  const JournalContents after = readJournal(f, id);
  ASSERT_EQ(after.records.size(), 5u);
  EXPECT_EQ(after.records[4].payload, "after the crash");
  EXPECT_EQ(after.torn_bytes, 0u);
  // A limit (a cut of gcslam run) reads only what came before it.
  EXPECT_EQ(readJournal(f, id, after.records[2].offset).records.size(), 2u);
}

TEST(Checkpoint, ABitFlipInAWholeJournalRecordIsRefused) {
  const fs::path f = freshDir("journal_flip") / "graph.journal";
  {
    JournalWriter w(f, identity());
    w.append(1, "first");
    w.append(2, "second");
    w.flush();
  }
  const std::string bytes = readFile(f);
  const auto c = readJournal(f, identity());
  for (size_t i = 0; i < bytes.size(); ++i) {
    std::string b = bytes;
    b[i] = static_cast<char>(b[i] ^ 0x10);
    std::string why;
    try {
      const auto r = decodeJournal(b, "flipped", identity());
      // A flip in a length field may make the last record look torn: never a changed record.
      ASSERT_GE(i, c.records[0].offset) << "a flip in the header was accepted";
      for (size_t k = 0; k < r.records.size(); ++k) EXPECT_EQ(r.records[k].payload, c.records[k].payload) << i;
      EXPECT_GT(r.torn_bytes, 0u) << i;
    } catch (const Refused& e) {
      why = e.what();
      EXPECT_NE(why.find("flipped: byte"), std::string::npos) << why;
    }
  }
}

TEST(Checkpoint, TheWriterWritesInOrderAndRetriesAFileUntilItCanBeWritten) {
  for (const Execution e : {Execution::Inline, Execution::Background}) {
    const fs::path d = freshDir(e == Execution::Inline ? "writer_inline" : "writer_background");
    const fs::path later = d / "not_yet";
    Writer w(e);
    w.write(d / "a.snap", "1", Writer::Kind::Replace);
    w.write(d / "a.snap", "2", Writer::Kind::Replace);
    w.write(later / "kept.bin", "kept", Writer::Kind::Keep);  // its folder does not exist yet: fails
    w.write(d / "b.snap", "after", Writer::Kind::Replace);
    w.drain();
    EXPECT_EQ(readFile(d / "a.snap"), "2");
    EXPECT_GE(w.stats().failures, 1);
    EXPECT_NE(w.stats().failing.find("not_yet"), std::string::npos) << w.stats().failing;
    EXPECT_FALSE(fs::exists(d / "b.snap")) << "a job after a failing Keep job waits for it";
    fs::create_directories(later);  // space returns
    w.write(d / "c.snap", "c", Writer::Kind::Replace);
    w.drain();
    // Background: the retry may come after the drain returned on the first failure.
    for (int i = 0; i < 100 && !fs::exists(d / "c.snap"); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    EXPECT_EQ(readFile(later / "kept.bin"), "kept");
    EXPECT_EQ(readFile(d / "b.snap"), "after");
    EXPECT_EQ(readFile(d / "c.snap"), "c");
    EXPECT_TRUE(w.stats().failing.empty());
    for (const auto& f : fs::directory_iterator(d))
      EXPECT_EQ(f.path().string().find(".tmp."), std::string::npos) << "left behind: " << f.path();
  }
}
