// The ROS 2 tests' second peer: eProsima Fast DDS 2.9 (Debian's
// libfastrtps-dev, the family ROS 2 Humble ships as its default
// middleware), with the message types fastddsgen generates from ros2.idl.
//
//   fastdds-peer publish SCRIPT [--domain D]
//       publishes the lab's messages of SCRIPT (tests/ros2/peer.py
//       `script` writes it from a recording) at their recorded times, on
//       ROS 2's DDS topics (`rt/...`), once every writer has matched a
//       reader; prints `ready`, then `done N`.
//   fastdds-peer drive SCRIPT --command-topic T --out F [--domain D]
//       the same, and meanwhile takes T (a Float64MultiArray, reliable,
//       keep last 10, as a forward command controller subscribes) and
//       writes what came, with when, to F (JSON), 2 s after the state ends.
//
// SCRIPT has one message per line: `LOG_NS TOPIC J SEC NSEC FRAME n NAME..
// n POS.. n VEL.. n EFF..` (a JointState), `LOG_NS TOPIC M n DATA..` (a
// Float64MultiArray), `LOG_NS TOPIC W SEC NSEC FRAME FX FY FZ TX TY TZ` (a
// WrenchStamped); FRAME is `-` when empty.

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "ros2PubSubTypes.h"

using namespace eprosima::fastdds::dds;
namespace sm = sensor_msgs::msg::dds_;
namespace st = std_msgs::msg::dds_;
namespace gm = geometry_msgs::msg::dds_;

static double wall() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

struct Line {
  long long ns = 0;
  std::string topic;
  char kind = 0;
  sm::JointState_ js;
  st::Float64MultiArray_ ma;
  gm::WrenchStamped_ ws;
};

static std::vector<double> doubles(std::istringstream& in) {
  size_t n = 0;
  in >> n;
  std::vector<double> v(n);
  for (auto& x : v) in >> x;
  return v;
}

static void header(std::istringstream& in, st::Header_& h) {
  int sec = 0;
  unsigned nsec = 0;
  std::string frame;
  in >> sec >> nsec >> frame;
  h.stamp().sec(sec);
  h.stamp().nanosec(nsec);
  h.frame_id(frame == "-" ? "" : frame);
}

static std::vector<Line> read_script(const std::string& path) {
  std::ifstream f(path);
  if (!f) {
    std::cerr << "cannot read " << path << "\n";
    std::exit(2);
  }
  std::vector<Line> out;
  std::string text;
  while (std::getline(f, text)) {
    std::istringstream in(text);
    Line l;
    in >> l.ns >> l.topic >> l.kind;
    if (l.kind == 'J') {
      header(in, l.js.header());
      size_t n = 0;
      in >> n;
      std::vector<std::string> names(n);
      for (auto& s : names) in >> s;
      l.js.name(names);
      l.js.position(doubles(in));
      l.js.velocity(doubles(in));
      l.js.effort(doubles(in));
    } else if (l.kind == 'M') {
      l.ma.data(doubles(in));
    } else if (l.kind == 'W') {
      header(in, l.ws.header());
      double v[6];
      for (double& x : v) in >> x;
      gm::Vector3_ force, torque;
      force.x(v[0]); force.y(v[1]); force.z(v[2]);
      torque.x(v[3]); torque.y(v[4]); torque.z(v[5]);
      l.ws.wrench().force(force);
      l.ws.wrench().torque(torque);
    } else {
      std::cerr << "bad line: " << text << "\n";
      std::exit(2);
    }
    out.push_back(std::move(l));
  }
  return out;
}

// The commands a forward command controller would take.
class Commands : public DataReaderListener {
 public:
  void on_data_available(DataReader* r) override {
    st::Float64MultiArray_ m;
    SampleInfo info;
    while (r->take_next_sample(&m, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      std::ostringstream e;
      e.precision(17);
      e << "[" << wall() << ", [";
      for (size_t i = 0; i < m.data().size(); ++i) e << (i ? ", " : "") << m.data()[i];
      e << "], [";
      for (size_t i = 0; i < m.layout().dim().size(); ++i)
        e << (i ? ", " : "") << "\"" << m.layout().dim()[i].label() << "\"";
      e << "]]";
      std::lock_guard<std::mutex> g(lock);
      got.push_back(e.str());
    }
  }
  std::mutex lock;
  std::vector<std::string> got;
};

static DataWriterQos lab_qos() {
  // As a ROS 2 publisher's default profile: reliable, keep last 10, volatile.
  DataWriterQos q = DATAWRITER_QOS_DEFAULT;
  q.reliability().kind = RELIABLE_RELIABILITY_QOS;
  q.history().kind = KEEP_LAST_HISTORY_QOS;
  q.history().depth = 10;
  q.durability().kind = VOLATILE_DURABILITY_QOS;
  return q;
}

int main(int argc, char** argv) {
  if (argc < 3) {
    std::cerr << "usage: fastdds-peer publish|drive SCRIPT [--domain D] [--command-topic T --out F]\n";
    return 2;
  }
  std::string mode = argv[1], script = argv[2], command_topic, out;
  int domain = 0;
  for (int i = 3; i + 1 < argc; i += 2) {
    std::string k = argv[i];
    if (k == "--domain") domain = std::stoi(argv[i + 1]);
    else if (k == "--command-topic") command_topic = argv[i + 1];
    else if (k == "--out") out = argv[i + 1];
    else { std::cerr << "unknown option " << k << "\n"; return 2; }
  }
  auto msgs = read_script(script);
  if (msgs.empty()) { std::cerr << "no messages in " << script << "\n"; return 2; }
  auto* dp = DomainParticipantFactory::get_instance()->create_participant(domain, PARTICIPANT_QOS_DEFAULT);
  if (!dp) { std::cerr << "no participant\n"; return 1; }
  TypeSupport js(new sm::JointState_PubSubType()), ma(new st::Float64MultiArray_PubSubType()),
      ws(new gm::WrenchStamped_PubSubType());
  for (auto* t : {&js, &ma, &ws}) t->register_type(dp);
  auto* pub = dp->create_publisher(PUBLISHER_QOS_DEFAULT);
  std::map<std::string, DataWriter*> writers;
  for (auto& l : msgs) {
    if (writers.count(l.topic)) continue;
    auto& ty = l.kind == 'J' ? js : l.kind == 'M' ? ma : ws;
    auto* topic = dp->create_topic("rt" + l.topic, ty.get_type_name(), TOPIC_QOS_DEFAULT);
    writers[l.topic] = pub->create_datawriter(topic, lab_qos());
  }
  Commands commands;
  DataReader* reader = nullptr;
  if (mode == "drive") {
    auto* topic = dp->create_topic("rt" + command_topic, ma.get_type_name(), TOPIC_QOS_DEFAULT);
    DataReaderQos q = DATAREADER_QOS_DEFAULT;
    q.reliability().kind = RELIABLE_RELIABILITY_QOS;
    q.history().kind = KEEP_LAST_HISTORY_QOS;
    q.history().depth = 10;
    reader = dp->create_subscriber(SUBSCRIBER_QOS_DEFAULT)->create_datareader(topic, q, &commands);
  }
  // Every writer matched, within 20 s.
  auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  for (;;) {
    bool all = true;
    for (auto& [name, w] : writers) {
      PublicationMatchedStatus s;
      w->get_publication_matched_status(s);
      all = all && s.current_count > 0;
    }
    if (all) break;
    if (std::chrono::steady_clock::now() > deadline) { std::cout << "no subscriber" << std::endl; return 2; }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::cout << "ready" << std::endl;
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  double started = wall();
  auto start = std::chrono::steady_clock::now();
  long long t0 = msgs.front().ns;
  size_t sent = 0;
  for (auto& l : msgs) {
    std::this_thread::sleep_until(start + std::chrono::nanoseconds(l.ns - t0));
    void* m = l.kind == 'J' ? static_cast<void*>(&l.js) : l.kind == 'M' ? static_cast<void*>(&l.ma) : static_cast<void*>(&l.ws);
    if (writers[l.topic]->write(m)) ++sent;
  }
  double ended = wall();
  std::cout << "done " << sent << std::endl;
  if (reader) {
    std::this_thread::sleep_for(std::chrono::seconds(2));
    std::ofstream f(out);
    f.precision(17);
    f << "{\"started\": " << started << ", \"state_ended\": " << ended << ", \"commands\": [";
    std::lock_guard<std::mutex> g(commands.lock);
    for (size_t i = 0; i < commands.got.size(); ++i) f << (i ? ", " : "") << commands.got[i];
    f << "]}\n";
  }
  dp->delete_contained_entities();
  DomainParticipantFactory::get_instance()->delete_participant(dp);
  return 0;
}
