<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of every heli-afsmc process (FASTRTPS_DEFAULT_PROFILES_FILE, set by
     heli_common.ros.rosenv). The builtin flow controllers' sender thread (dds.asyn) busy-waits in
     Fast DDS 2.14 (FlowControllerImpl::run: it spins on writers_interested_in_remove, on a
     writer's mutex try_lock and on a failed delivery, without sleeping or yielding). A paced
     node runs on SCHED_FIFO and its threads inherit that policy: this one must not, or it keeps
     the core from the very thread it waits for. On the default scheduler it is preempted by
     that thread at once. See heli_common/scheduling.py.
     Participants announce themselves every 0.5 s (Fast DDS's default: 3 s): a busy participant
     answers a newcomer by its next announcement, so a new process lists a running graph within
     about a second (the domain probe of fly and up, heli_afsmc/rosjobs.py DOMAIN_PROBE_S).
     The lease is 3 s (Fast DDS's default: 20 s). A reader whose shared-memory port does not answer
     the transport's health check for 1 s (its process killed, or starved of CPU) is marked not ok;
     from then on every write to it drops the port (SharedMemTransport::push_discard, "Port
     inconsistent. Port dropped") and opens it again (find_port -> open_port_internal: the health
     check fails, the segment is removed and created anew and zeroed), per write, until the reader
     answers or its participant's lease runs out (py-spy dump, native frames; Fast DDS 2.14 source). A killed
     node costs its writers dearly: with the controller killed in a paced
     (0.5) processes flight, heli_sim_node's and trajectory_node's main threads went from 31 % and
     19 % of a core to 52 % each, on SCHED_FIFO, and the controller's new process took 6.7 s of sim
     time to start beside them; with this lease, 1.5 s. A SIGKILLed node leaves the graph after
     2.8 s here (20 s at the default). A starved reader is alive and keeps its lease: what bounds
     that feedback (writers on SCHED_FIFO that pay more the longer a reader starves) is the
     starvation guard (heli_common/flightwatch.py). Liveliness is asserted by the Fast DDS event
     thread every 0.5 s: a participant is dropped only if that thread gets no CPU for 3 s. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="heli_afsmc" is_default_profile="true">
      <rtps>
        <builtin_controllers_sender_thread>
          <scheduling_policy>0</scheduling_policy>
          <priority>0</priority>
        </builtin_controllers_sender_thread>
        <builtin>
          <discovery_config>
            <leaseDuration>
              <sec>3</sec>
              <nanosec>0</nanosec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
