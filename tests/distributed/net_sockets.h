#pragma once
// The TCP sockets of a set of processes, read from /proc: the inodes of their socket descriptors
// (/proc/<pid>/fd) matched against the rows of /proc/net/tcp and tcp6.

#include <dirent.h>
#include <unistd.h>

#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace stal3d::test {

struct TcpSocket {
  std::string address;  // the local address as /proc/net writes it: hex, host byte order per 32-bit word
  int port = 0;
  bool ipv6 = false;
  bool listening = false;
  bool loopback() const {
    if (!ipv6) return address.size() == 8 && address.substr(6, 2) == "7F";  // 127.x.x.x
    // ::1, or ::ffff:127.x.x.x (an IPv4-mapped loopback address).
    return address == "00000000000000000000000001000000" ||
           (address.substr(0, 24) == "0000000000000000FFFF0000" && address.substr(30, 2) == "7F");
  }
};

inline std::set<std::string> socket_inodes(int pid) {
  std::set<std::string> inodes;
  const std::string dir = "/proc/" + std::to_string(pid) + "/fd";
  DIR* d = ::opendir(dir.c_str());
  if (d == nullptr) return inodes;
  while (dirent* e = ::readdir(d)) {
    char target[256];
    const ssize_t n = ::readlink((dir + "/" + e->d_name).c_str(), target, sizeof(target) - 1);
    if (n <= 0) continue;
    const std::string t(target, static_cast<size_t>(n));
    if (t.rfind("socket:[", 0) == 0) inodes.insert(t.substr(8, t.size() - 9));
  }
  ::closedir(d);
  return inodes;
}

// The children of `pid` (from /proc/<child>/stat's parent field).
inline std::vector<int> children_of(int pid) {
  std::vector<int> out;
  DIR* d = ::opendir("/proc");
  if (d == nullptr) return out;
  while (dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (name.empty() || name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream stat("/proc/" + name + "/stat");
    std::string line;
    if (!std::getline(stat, line)) continue;
    const size_t close = line.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(line.substr(close + 2));
    std::string state;
    int ppid = 0;
    rest >> state >> ppid;
    if (ppid == pid) out.push_back(std::stoi(name));
  }
  ::closedir(d);
  return out;
}

// Every TCP socket of `pids`; `listening_only` keeps the LISTEN ones.
inline std::vector<TcpSocket> tcp_sockets(const std::vector<int>& pids, bool listening_only = false) {
  std::set<std::string> inodes;
  for (int p : pids) {
    const std::set<std::string> s = socket_inodes(p);
    inodes.insert(s.begin(), s.end());
  }
  std::vector<TcpSocket> out;
  for (const char* table : {"/proc/net/tcp", "/proc/net/tcp6"}) {
    std::ifstream in(table);
    std::string line;
    std::getline(in, line);  // header
    while (std::getline(in, line)) {
      std::istringstream f(line);
      std::string slot, local, remote, state, queues, timer, retr, uid, timeout, inode;
      f >> slot >> local >> remote >> state >> queues >> timer >> retr >> uid >> timeout >> inode;
      if (!inodes.count(inode) || (listening_only && state != "0A")) continue;  // 0A = LISTEN
      TcpSocket s;
      s.listening = state == "0A";
      const size_t colon = local.find(':');
      s.address = local.substr(0, colon);
      s.port = std::stoi(local.substr(colon + 1), nullptr, 16);
      s.ipv6 = std::string(table).back() == '6';
      out.push_back(s);
    }
  }
  return out;
}

}  // namespace stal3d::test
