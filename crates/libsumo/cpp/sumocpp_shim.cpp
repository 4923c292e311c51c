// A C face for the few libsumo C++ calls leaseway makes, so that Rust can drive SUMO's own
// C++ library (libsumocpp.so from the eclipse-sumo wheel) without Python in between, or
// read and command the SUMO inside the Python libsumo module (built a second time, linked
// against that module's `_libsumo.so`, which exports the same C++ functions).
// Every function returns 0 on success, 1 when SUMO refused (TraCIException or any other
// C++ exception), 2 when SUMO cannot go on (FatalTraCIError); lw_error() says why.
// Strings handed out stay valid until the next call of the same function.
#include <libsumo/Simulation.h>
#include <libsumo/Vehicle.h>
#include <libsumo/Person.h>
#include <dlfcn.h>
#include <string>
#include <vector>

namespace {
std::string last_error;

template <typename F> int guarded(F f) {
    try {
        f();
        return 0;
    } catch (const libsumo::FatalTraCIError& e) {
        last_error = e.what();
        return 2;
    } catch (const std::exception& e) {
        last_error = e.what();
        return 1;
    } catch (...) {
        last_error = "unknown C++ exception";
        return 1;
    }
}

// The last read, owned here; the records point into these strings.
std::vector<std::string> vehicle_ids, vehicle_roads, person_ids, person_roads, route;
std::vector<const char*> route_ptrs;
std::string fixed_type;
std::vector<libsumo::TraCICollision> collisions;
}  // namespace

extern "C" {

struct LwVehicle {
    const char* id;
    const char* road;
    double x, y, angle, speed;
    int lane;
    int signals;
};

struct LwPerson {
    const char* id;
    const char* road;
    double x, y, angle, speed;
};

struct LwCollision {
    const char* collider;
    const char* victim;
    const char* kind;
    const char* lane;
};

const char* lw_error() { return last_error.c_str(); }

// The file of the shared object that this shim's libsumo calls land in, so that the caller
// can check it is the copy of SUMO it means (the Python module it imported, say).
int lw_library(const char** path) {
    Dl_info info;
    if (dladdr(reinterpret_cast<void*>(&libsumo::Vehicle::getIDList), &info) == 0 ||
        info.dli_fname == nullptr) {
        last_error = "dladdr found no shared object for libsumo::Vehicle::getIDList";
        return 1;
    }
    *path = info.dli_fname;
    return 0;
}

int lw_start(int argc, const char* const* argv) {
    return guarded([&] {
        std::vector<std::string> cmd(argv, argv + argc);
        libsumo::Simulation::start(cmd);
    });
}

int lw_step(double* time) {
    return guarded([&] {
        libsumo::Simulation::step();
        *time = libsumo::Simulation::getTime();
    });
}

int lw_close() {
    return guarded([] { libsumo::Simulation::close(); });
}

int lw_min_expected(int* n) {
    return guarded([&] { *n = libsumo::Simulation::getMinExpectedNumber(); });
}

// Every vehicle's moving state, in SUMO's id-list order: `*out` points at `*n` records,
// valid until the next call.
static std::vector<LwVehicle> vehicle_buf;
int lw_vehicles(const LwVehicle** out, size_t* n) {
    return guarded([&] {
        vehicle_ids = libsumo::Vehicle::getIDList();
        vehicle_roads.resize(vehicle_ids.size());
        vehicle_buf.resize(vehicle_ids.size());
        for (size_t i = 0; i < vehicle_ids.size(); ++i) {
            const std::string& id = vehicle_ids[i];
            const libsumo::TraCIPosition p = libsumo::Vehicle::getPosition(id);
            // Edge and lane index from the lane id (`<edge>_<index>`, internal lanes too):
            // one lookup of the vehicle instead of two; SUMO's own answers where a vehicle
            // is on no lane.
            std::string lane = libsumo::Vehicle::getLaneID(id);
            const size_t cut = lane.rfind('_');
            int index = -1;
            if (cut != std::string::npos && cut > 0 && cut + 1 < lane.size() &&
                lane.find_first_not_of("0123456789", cut + 1) == std::string::npos) {
                index = std::stoi(lane.substr(cut + 1));
                lane.resize(cut);
                vehicle_roads[i] = std::move(lane);
            } else {
                vehicle_roads[i] = libsumo::Vehicle::getRoadID(id);
                index = libsumo::Vehicle::getLaneIndex(id);
            }
            vehicle_buf[i] = LwVehicle{id.c_str(), vehicle_roads[i].c_str(), p.x, p.y,
                                       libsumo::Vehicle::getAngle(id),
                                       libsumo::Vehicle::getSpeed(id), index,
                                       libsumo::Vehicle::getSignals(id)};
        }
        *out = vehicle_buf.data();
        *n = vehicle_buf.size();
    });
}

int lw_vehicle_fixed(const char* id, const char** vtype, double* length, double* width) {
    return guarded([&] {
        fixed_type = libsumo::Vehicle::getTypeID(id);
        *vtype = fixed_type.c_str();
        *length = libsumo::Vehicle::getLength(id);
        *width = libsumo::Vehicle::getWidth(id);
    });
}

static std::vector<LwPerson> person_buf;
int lw_persons(const LwPerson** out, size_t* n) {
    return guarded([&] {
        person_ids = libsumo::Person::getIDList();
        person_roads.resize(person_ids.size());
        person_buf.resize(person_ids.size());
        for (size_t i = 0; i < person_ids.size(); ++i) {
            const std::string& id = person_ids[i];
            const libsumo::TraCIPosition p = libsumo::Person::getPosition(id);
            person_roads[i] = libsumo::Person::getRoadID(id);
            person_buf[i] = LwPerson{id.c_str(), person_roads[i].c_str(), p.x, p.y,
                                     libsumo::Person::getAngle(id),
                                     libsumo::Person::getSpeed(id)};
        }
        *out = person_buf.data();
        *n = person_buf.size();
    });
}

int lw_route(const char* id, const char* const** edges, size_t* n) {
    return guarded([&] {
        route = libsumo::Vehicle::getRoute(id);
        route_ptrs.clear();
        for (const std::string& e : route) route_ptrs.push_back(e.c_str());
        *edges = route_ptrs.data();
        *n = route_ptrs.size();
    });
}

int lw_add_vehicle(const char* id, const char* route_id, const char* vtype,
                   const char* depart_lane, const char* depart_speed) {
    return guarded([&] {
        libsumo::Vehicle::add(id, route_id, vtype, "now", depart_lane, "base", depart_speed);
    });
}

int lw_set_speed(const char* id, double speed) {
    return guarded([&] { libsumo::Vehicle::setSpeed(id, speed); });
}

int lw_set_speed_mode(const char* id, int mode) {
    return guarded([&] { libsumo::Vehicle::setSpeedMode(id, mode); });
}

int lw_set_lane_change_mode(const char* id, int mode) {
    return guarded([&] { libsumo::Vehicle::setLaneChangeMode(id, mode); });
}

int lw_move_to_xy(const char* id, const char* edge, int lane, double x, double y,
                  double angle, int keep_route) {
    return guarded([&] { libsumo::Vehicle::moveToXY(id, edge, lane, x, y, angle, keep_route); });
}

static std::vector<LwCollision> collision_buf;
int lw_collisions(const LwCollision** out, size_t* n) {
    return guarded([&] {
        collisions = libsumo::Simulation::getCollisions();
        collision_buf.clear();
        for (const libsumo::TraCICollision& c : collisions) {
            collision_buf.push_back(LwCollision{c.collider.c_str(), c.victim.c_str(),
                                                c.type.c_str(), c.lane.c_str()});
        }
        *out = collision_buf.data();
        *n = collision_buf.size();
    });
}

}  // extern "C"
