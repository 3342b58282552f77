#include "common/body/kinematic_tree.h"

#include <stdexcept>
#include <utility>

#include "common/body/rotation.h"

namespace swimcap::body {

Rigid3 ToRigid(const LinkParameters& parameters) {
  return Rigid3{ExpSO3(parameters.rotation_vector), parameters.translation};
}

LinkParameters ToLinkParameters(const Rigid3& transform) {
  return LinkParameters{LogSO3(transform.rotation), transform.translation};
}

int KinematicTree::AddSegment(std::string name, int parent, const Rigid3& parent_from_segment) {
  if (parent < 0) {
    if (root_ >= 0) throw std::invalid_argument("KinematicTree: second root '" + name + "'");
    root_ = size();
    parent = -1;
  } else if (parent >= size()) {
    throw std::invalid_argument("KinematicTree: segment '" + name + "' has unknown parent " +
                                std::to_string(parent));
  }
  names_.push_back(std::move(name));
  parents_.push_back(parent);
  parent_from_segment_.push_back(parent < 0 ? Rigid3{} : parent_from_segment);
  RebuildOrder();
  return size() - 1;
}

int KinematicTree::Find(const std::string& name) const {
  for (int i = 0; i < size(); ++i) {
    if (names_[i] == name) return i;
  }
  return -1;
}

std::vector<int> KinematicTree::Children(int segment) const {
  std::vector<int> children;
  for (int i = 0; i < size(); ++i) {
    if (parents_[i] == segment) children.push_back(i);
  }
  return children;
}

void KinematicTree::set_parent_from_segment(int segment, const Rigid3& parent_from_segment) {
  parent_from_segment_.at(segment) = parent_from_segment;
}

void KinematicTree::RebuildOrder() {
  order_.clear();
  if (root_ < 0) return;
  order_.push_back(root_);
  for (std::size_t head = 0; head < order_.size(); ++head) {
    for (int child : Children(order_[head])) order_.push_back(child);
  }
}

std::vector<Rigid3> KinematicTree::ForwardKinematics(const Rigid3& world_from_root) const {
  std::vector<Rigid3> world_from_segment(names_.size());
  for (int segment : order_) {
    world_from_segment[segment] =
        segment == root_ ? world_from_root
                         : world_from_segment[parents_[segment]] * parent_from_segment_[segment];
  }
  return world_from_segment;
}

KinematicTree KinematicTree::RerootedAt(int new_root) const {
  if (new_root < 0 || new_root >= size()) {
    throw std::invalid_argument("KinematicTree::RerootedAt: no segment " +
                                std::to_string(new_root));
  }
  KinematicTree out;
  out.names_ = names_;
  out.parents_ = parents_;
  out.parent_from_segment_ = parent_from_segment_;
  // Walk from the new root up to the old root, reversing each link on the way.
  int child = new_root;
  int parent = parents_[child];
  out.parents_[new_root] = -1;
  out.parent_from_segment_[new_root] = Rigid3{};
  while (parent >= 0) {
    const int grandparent = parents_[parent];
    out.parents_[parent] = child;
    out.parent_from_segment_[parent] = parent_from_segment_[child].Inverse();
    child = parent;
    parent = grandparent;
  }
  out.root_ = new_root;
  out.RebuildOrder();
  return out;
}

}  // namespace swimcap::body
