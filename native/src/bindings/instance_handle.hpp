// What a Python kdcast.InstanceTree holds: the current two-level tree, replaced whole by update().
// A query or a render takes the tree it started with (a shared pointer), so an update() from
// another Python thread while the GIL is released never changes a tree under a running query.
#pragma once
#include <memory>
#include <mutex>

#include "kdcast/instance_tree.hpp"

namespace kdcast::bindings {

class InstanceTreeHandle {
public:
    explicit InstanceTreeHandle(std::shared_ptr<const InstanceTree> tree) : tree_(std::move(tree)) {}

    std::shared_ptr<const InstanceTree> get() const {
        std::lock_guard<std::mutex> lock(mutex_);
        return tree_;
    }
    void set(std::shared_ptr<const InstanceTree> tree) {
        std::lock_guard<std::mutex> lock(mutex_);
        tree_ = std::move(tree);
    }

private:
    mutable std::mutex mutex_;
    std::shared_ptr<const InstanceTree> tree_;
};

}  // namespace kdcast::bindings
