//! The process's iceoryx2 node and the factory of its typed ports.

use iceoryx2::prelude::*;
use skyloop_types::topics::Topic;

use crate::error::{Result, RuntimeError};
use crate::message::Message;
use crate::names;
use crate::ports::{Publisher, ServiceLimits, Subscriber, SubscriberOptions, TopicServices};
use crate::shutdown;

/// Who this process is and which run it belongs to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeOptions {
    /// Vehicle id, the `<vehicle>` of `skyloop/<vehicle>/<topic>`.
    pub vehicle: String,
    /// iceoryx2 global prefix (`config.global.prefix`), unique per run: processes only see
    /// each other when their prefixes are equal. See [`names::validate_prefix`] for the form
    /// and [`names::unique_prefix`] to make one.
    pub prefix: String,
    /// Node name (shown by `iox2 node list` and in logs).
    pub name: String,
    pub limits: ServiceLimits,
}

impl NodeOptions {
    pub fn new(
        vehicle: impl Into<String>,
        prefix: impl Into<String>,
        name: impl Into<String>,
    ) -> Self {
        Self {
            vehicle: vehicle.into(),
            prefix: prefix.into(),
            name: name.into(),
            limits: ServiceLimits::default(),
        }
    }
}

/// The iceoryx2 configuration of a run: defaults plus the run's prefix.
///
/// Built from `Config::default()` rather than `Config::global_config()` on purpose: the
/// latter reads the first `iceoryx2.toml` found in the working directory, the user's home
/// or /etc, which would make a run depend on where it was started.
pub(crate) fn config_for_prefix(prefix: &str) -> Result<Config> {
    names::validate_prefix(prefix)?;
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|e| RuntimeError::InvalidName {
            what: "prefix",
            value: prefix.to_owned(),
            reason: format!("{e:?}"),
        })?;
    // Dead nodes are cleaned up by the launcher alone, at moments it chooses: before a run, when
    // a node dies (before its restart) and after the run (`hygiene`). Left on, iceoryx2 scans for
    // dead nodes whenever any node is created or opens a service, so the six nodes of a starting
    // graph scan each other while they are being created; a node between its details file and its
    // monitor token can then look dead to a peer and have its resources removed under it. A
    // lockstep graph that, once in a while, never received a sample published to it is the
    // suspected consequence (seen twice in full-suite runs, never reproduced alone).
    config.global.node.cleanup_dead_nodes_on_creation = false;
    config.global.node.cleanup_dead_nodes_on_destruction = false;
    config.global.service.cleanup_dead_nodes_on_open = false;
    Ok(config)
}

/// One process's iceoryx2 node. Create it once, then its ports.
///
/// Ports are not `Send` (iceoryx2's `ipc::Service` is single-threaded): create them on the
/// thread that uses them; a second thread makes its own `Runtime`.
#[derive(Debug)]
pub struct Runtime {
    // Ports hold their own reference to the node's shared state, so dropping the Runtime
    // before its ports is fine; the node's files go when the last of them is dropped.
    node: Node<ipc::Service>,
    options: NodeOptions,
}

impl Runtime {
    /// Creates the node (and installs the SIGINT/SIGTERM handler, see [`shutdown`]).
    /// It does not clean up after dead nodes of the prefix: the launcher does that, at moments
    /// it chooses ([`crate::cleanup_dead_nodes`]).
    pub fn new(options: NodeOptions) -> Result<Self> {
        names::validate_vehicle(&options.vehicle)?;
        let config = config_for_prefix(&options.prefix)?;
        let node_name = NodeName::new(&options.name).map_err(|e| RuntimeError::InvalidName {
            what: "node name",
            value: options.name.clone(),
            reason: format!("{e:?}"),
        })?;
        shutdown::install_shutdown_handler()?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| {
                RuntimeError::ipc(
                    format!(
                        "creating node {:?} with prefix {:?}",
                        options.name, options.prefix
                    ),
                    e,
                )
            })?;
        tracing::debug!(node = %options.name, prefix = %options.prefix, vehicle = %options.vehicle, "iceoryx2 node up");
        Ok(Self { node, options })
    }

    pub fn options(&self) -> &NodeOptions {
        &self.options
    }

    /// `skyloop/<vehicle>/<topic>` for this runtime's vehicle.
    pub fn service_name(&self, topic: &str) -> String {
        names::service_name(&self.options.vehicle, topic)
    }

    /// Both service names of `topic`, checked: data and wake-up.
    fn services_of<T>(&self, topic: &Topic<T>) -> Result<TopicServices> {
        for name in [topic.name(), topic.event(), topic.batch()] {
            names::validate_topic(name)?;
        }
        Ok(TopicServices {
            data: self.service_name(topic.name()),
            event: self.service_name(topic.event()),
            batch: self.service_name(topic.batch()),
        })
    }

    /// A publisher on `topic` (`skyloop/<vehicle>/<topic>`), with its wake-up notifier.
    pub fn publisher<T: Message>(&self, topic: &Topic<T>) -> Result<Publisher<T>> {
        Publisher::create(&self.node, self.services_of(topic)?, &self.options.limits)
    }

    /// A subscriber on `topic` with [`SubscriberOptions::default`].
    pub fn subscriber<T: Message>(&self, topic: &Topic<T>) -> Result<Subscriber<T>> {
        self.subscriber_with(topic, SubscriberOptions::default())
    }

    pub fn subscriber_with<T: Message>(
        &self,
        topic: &Topic<T>,
        options: SubscriberOptions,
    ) -> Result<Subscriber<T>> {
        Subscriber::create(
            &self.node,
            self.services_of(topic)?,
            &self.options.limits,
            options,
        )
    }
}
