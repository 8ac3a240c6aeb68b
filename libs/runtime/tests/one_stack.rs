//! One stack per vehicle, with real processes: a service refuses to start
//! while the same service of the same stack is alive, but not after it was
//! killed; an actuator topic takes a single publisher, and a publisher that
//! restarts after SIGKILL takes the dead one's place; an actuator topic that
//! another process created first with more publisher slots is refused.

use std::time::Duration;
use uam_msgs::*;
use uam_runtime::{CommonArgs, Flow, Ipc, Runtime, RuntimeError};
use uam_test_support::{spawn_test_child, unique_prefix, wait_for};

fn args(prefix: &str) -> CommonArgs {
    CommonArgs {
        ipc_prefix: prefix.to_string(),
        ..Default::default()
    }
}

/// Child mode `service`: the service `solo` of the stack, running until killed.
fn service_main() {
    let prefix = std::env::var("UAM_IPC_PREFIX").unwrap();
    let airframe = uam_config::Airframe::paper();
    let mut rt = Runtime::new("solo", NodeId::Planner, &args(&prefix), &airframe).unwrap();
    rt.spin(|_, _| Flow::Continue).unwrap();
}

/// Child mode `actuator`: publishes `plan/joint_velocity` with q̇₀ = generation.
fn actuator_main() {
    let prefix = std::env::var("UAM_IPC_PREFIX").unwrap();
    let generation: f64 = std::env::var("UAM_TEST_GEN").unwrap().parse().unwrap();
    let ipc = Ipc::new("test-actuator", &prefix).unwrap();
    let mut p = ipc.publisher(&topics::PLAN_JOINT_VELOCITY).unwrap();
    loop {
        let mut m = JointVelocityRef {
            count: 1,
            ..Default::default()
        };
        m.qdot_radps[0] = generation;
        p.publish(m).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Creates `topic`'s service as the stack would (same payload type, the
/// same QoS) but with [`FOREIGN_PUBLISHERS`] publisher slots, and a
/// publisher on it, through iceoryx2 directly.
fn create_foreign<T: Message>(
    node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    prefix: &str,
    topic: &Topic<T>,
) -> iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, T, ()> {
    let name = uam_runtime::service_name(prefix, topic.name());
    let name: iceoryx2::prelude::ServiceName = name.as_str().try_into().unwrap();
    node.service_builder(&name)
        .publish_subscribe::<T>()
        .max_nodes(uam_runtime::MAX_NODES)
        .max_publishers(FOREIGN_PUBLISHERS)
        .max_subscribers(uam_runtime::MAX_SUBSCRIBERS)
        .subscriber_max_buffer_size(uam_runtime::BUFFER)
        .history_size(0)
        .enable_safe_overflow(true)
        .create()
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap()
}

/// Publisher slots the foreign process gives the actuator topics.
const FOREIGN_PUBLISHERS: usize = 4;

/// Child mode `foreign`: a process that is not the stack creates the three
/// actuator topics first, with [`FOREIGN_PUBLISHERS`] publisher slots each,
/// and keeps them open until killed.
fn foreign_main() {
    use iceoryx2::prelude::*;
    let prefix = std::env::var("UAM_IPC_PREFIX").unwrap();
    let node = NodeBuilder::new()
        .name(&"foreign".try_into().unwrap())
        .create::<ipc::Service>()
        .unwrap();
    let _ports = (
        create_foreign(&node, &prefix, &topics::PLAN_JOINT_VELOCITY),
        create_foreign(&node, &prefix, &topics::PLAN_BODY_VELOCITY),
        create_foreign(&node, &prefix, &topics::PLAN_GRIPPER),
    );
    loop {
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn child_entry() {
    match std::env::var("UAM_TEST_CHILD").as_deref() {
        Ok("service") => service_main(),
        Ok("actuator") => actuator_main(),
        Ok("foreign") => foreign_main(),
        _ => {}
    }
}

#[test]
fn a_second_stack_on_the_same_prefix_refuses_to_start_but_a_killed_one_does_not_block() {
    let prefix = unique_prefix("solo");
    let ipc = Ipc::new("test-parent", &prefix).unwrap();
    let health = ipc.subscriber(&topics::health("solo")).unwrap();
    let mut first = spawn_test_child("child_entry", "service", &prefix, &[]).expect("spawn child");
    assert!(
        wait_for(Duration::from_secs(10), || health.latest()).is_some(),
        "the first service never ran"
    );
    // While the first runs, the same service on the same prefix is refused, with the reason.
    let airframe = uam_config::Airframe::paper();
    let err = Runtime::new("solo", NodeId::Planner, &args(&prefix), &airframe)
        .err()
        .expect("a second uam-solo started on the same prefix");
    assert!(matches!(err, RuntimeError::AlreadyRunning { .. }), "{err}");
    let text = err.to_string();
    assert!(text.contains("already running"), "{text}");
    assert!(text.contains(&prefix), "{text}");
    assert!(text.contains(&first.id().to_string()), "{text}");
    // Another stack (another prefix) starts next to it.
    let other = prefix.clone() + "-other";
    Runtime::new("solo", NodeId::Planner, &args(&other), &airframe).expect("other prefix");
    // SIGKILL leaves a dead node behind: it does not block a restart.
    first.kill().unwrap();
    let rt = Runtime::new("solo", NodeId::Planner, &args(&prefix), &airframe);
    assert!(rt.is_ok(), "{:?}", rt.err().map(|e| e.to_string()));
}

#[test]
fn an_actuator_topic_takes_one_publisher_and_a_restart_after_sigkill_takes_its_place() {
    let prefix = unique_prefix("actuator");
    let ipc = Ipc::new("test-parent", &prefix).unwrap();
    let sub = ipc.subscriber(&topics::PLAN_JOINT_VELOCITY).unwrap();
    let generation = |g: f64| {
        wait_for(Duration::from_secs(10), || {
            sub.latest().filter(|r| r.msg.qdot_radps[0] == g)
        })
    };
    let mut first = spawn_test_child("child_entry", "actuator", &prefix, &[("UAM_TEST_GEN", "1")])
        .expect("spawn child");
    assert!(
        generation(1.0).is_some(),
        "no message of the first publisher"
    );
    // A second publisher (a second planner, a foreign client) is refused.
    let second = ipc.publisher(&topics::PLAN_JOINT_VELOCITY);
    let err = second.err().expect("a second publisher was admitted");
    assert!(err.to_string().contains("one publisher"), "{err}");
    // Other topics keep several publishers.
    let _a = ipc.publisher(&topics::PLAN_STATUS).unwrap();
    let _b = Ipc::new("test-other", &prefix)
        .unwrap()
        .publisher(&topics::PLAN_STATUS)
        .unwrap();
    // The publisher dies without cleaning up; its restart opens the topic again.
    first.kill().unwrap();
    let _second = spawn_test_child("child_entry", "actuator", &prefix, &[("UAM_TEST_GEN", "2")])
        .expect("spawn child");
    assert!(
        generation(2.0).is_some(),
        "the restarted publisher never got the topic"
    );
}

/// The stack's publisher and subscriber on `topic` both refuse it, naming
/// the topic and the publisher slots found.
fn refused<T: Message>(ipc: &Ipc, topic: &Topic<T>) {
    let want = ipc.service_name(topic.name());
    let errors = [
        ipc.publisher(topic).err().expect("publisher opened"),
        ipc.subscriber(topic).err().expect("subscriber opened"),
    ];
    for err in errors {
        match &err {
            RuntimeError::ActuatorTopicOpen {
                service,
                max_publishers,
            } => {
                assert_eq!(service, &want);
                assert_eq!(*max_publishers, FOREIGN_PUBLISHERS);
            }
            other => panic!("{} refused for another reason: {other}", topic.name()),
        }
        let text = err.to_string();
        assert!(
            text.contains(&want) && text.contains("admits 4 publishers"),
            "{text}"
        );
    }
}

#[test]
fn an_actuator_topic_created_first_by_another_process_with_more_publishers_is_refused() {
    use iceoryx2::prelude::*;
    let prefix = unique_prefix("foreign");
    let ipc = Ipc::new("test-parent", &prefix).unwrap();
    let _foreign = spawn_test_child("child_entry", "foreign", &prefix, &[]).expect("spawn child");
    let gripper: ServiceName = ipc
        .service_name(topics::PLAN_GRIPPER.name())
        .as_str()
        .try_into()
        .unwrap();
    let created = wait_for(Duration::from_secs(10), || {
        ipc::Service::does_exist(
            &gripper,
            ipc.node().config(),
            MessagingPattern::PublishSubscribe,
        )
        .ok()
        .filter(|&e| e)
    });
    assert!(
        created.is_some(),
        "the foreign process never created its topics"
    );
    refused(&ipc, &topics::PLAN_JOINT_VELOCITY);
    refused(&ipc, &topics::PLAN_BODY_VELOCITY);
    refused(&ipc, &topics::PLAN_GRIPPER);
    // A topic that is no actuator's opens as usual on the same prefix.
    ipc.subscriber(&topics::PLAN_STATUS).unwrap();
}
